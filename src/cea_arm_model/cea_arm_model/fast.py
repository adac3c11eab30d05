"""numba-compiled kernels for single states and plain loops over batches.

The numpy code in ``kinematics`` and ``dynamics`` is the reference; these kernels
compute the same formulas (link frames, p_E and Jv, recursive Newton-Euler, A(q) from
the centre-of-mass Jacobians, G(q), forward dynamics by Cholesky, one RK4 step, a run of
RK4 steps) without numpy's per-call overhead, so that one state costs microseconds. The
public functions dispatch here when numba imports; without numba (or with
``CEA_ARM_MODEL_NUMBA=0`` in the environment) they use the numpy path. Inputs are
validated by the callers; the single-state kernels only report non-finite input by
returning False, so the caller can
fall back to the validating path that names the problem.

Parameters travel as one flat float64 vector (``pack``), layout given by the offsets below.
Kernels are compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from numba import njit

from .hard_stops import apply_hard_stops
from .params import ArmParams

# Offsets into the packed parameter vector.
_ALPHA, _D, _OFF, _R = 0, 7, 14, 21  # (7,) each
_MASS = 28  # (6,)
_COM = 34  # (6, 3) row-major
_ICOM = 52  # (6, 3, 3) row-major, about G_i in R_i
_GRAV = 106  # (3,)
_REFL = 109  # (6,) reflected rotor inertia
_FV = 115  # (6,) viscous friction
_CA, _SA = 121, 128  # (7,) cos/sin of alpha
PACKED_SIZE = 135

# The hard-stop rule of the simulator, compiled for rk4_period. numba's disk cache of
# rk4_period does not notice a change of hard_stops.py: test_simulation.py's bit-identity
# test of the two paths catches a stale cache.
_apply_hard_stops = njit(cache=True)(apply_hard_stops)

_packed_cache: "weakref.WeakKeyDictionary[ArmParams, np.ndarray]" = weakref.WeakKeyDictionary()


def pack(params: ArmParams) -> np.ndarray:
    """The flat float64 parameter vector (PACKED_SIZE,) the kernels read (cached per params)."""
    pv = _packed_cache.get(params)
    if pv is None:
        pv = np.concatenate(
            [
                params.alpha, params.d, params.theta_offset, params.r, params.mass,
                params.com.ravel(), params.inertia_com.ravel(), params.gravity,
                params.reflected_inertia, params.viscous_friction,
                np.cos(params.alpha), np.sin(params.alpha),
            ]
        ).astype(float)
        assert pv.shape == (PACKED_SIZE,)
        pv.setflags(write=False)
        _packed_cache[params] = pv
    return pv


# ---------------------------------------------------------------- small vector helpers
@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _all_finite(x):
    for v in x.ravel():
        if not math.isfinite(v):
            return False
    return True


# ---------------------------------------------------------------- kinematics
@njit(cache=True)
def _frames(pv, q, rot, pos):
    """Fill rot (7, 3, 3) = R_0i and pos (7, 3) = p_0i for frames 1..6, E."""
    for i in range(7):
        th = pv[_OFF + i] + (q[i] if i < 6 else 0.0)
        ct, st = math.cos(th), math.sin(th)
        ca, sa = pv[_CA + i], pv[_SA + i]
        d, r = pv[_D + i], pv[_R + i]
        # local g_(i-1),i: rotation rows and translation (d, -r sa, r ca)
        l00, l01, l02 = ct, -st, 0.0
        l10, l11, l12 = ca * st, ca * ct, -sa
        l20, l21, l22 = sa * st, sa * ct, ca
        t0, t1, t2 = d, -r * sa, r * ca
        if i == 0:
            rot[0, 0, 0], rot[0, 0, 1], rot[0, 0, 2] = l00, l01, l02
            rot[0, 1, 0], rot[0, 1, 1], rot[0, 1, 2] = l10, l11, l12
            rot[0, 2, 0], rot[0, 2, 1], rot[0, 2, 2] = l20, l21, l22
            pos[0, 0], pos[0, 1], pos[0, 2] = t0, t1, t2
        else:
            for a in range(3):
                p0, p1, p2 = rot[i - 1, a, 0], rot[i - 1, a, 1], rot[i - 1, a, 2]
                rot[i, a, 0] = p0 * l00 + p1 * l10 + p2 * l20
                rot[i, a, 1] = p0 * l01 + p1 * l11 + p2 * l21
                rot[i, a, 2] = p0 * l02 + p1 * l12 + p2 * l22
                pos[i, a] = p0 * t0 + p1 * t1 + p2 * t2 + pos[i - 1, a]


@njit(cache=True, inline="always")
def _frame_buffers():
    """Scratch for ``_frames``: rotations R_0i (7, 3, 3) and origins p_0i (7, 3)."""
    return np.empty((7, 3, 3)), np.empty((7, 3))


@njit(cache=True)
def position_and_jv(pv, q, pe_out, jv_out):
    """p_0E (3,) and linear Jacobian Jv (3, 6) at q (6,); False if q is not finite."""
    if not _all_finite(q):
        return False
    rot, pos = _frame_buffers()
    _frames(pv, q, rot, pos)
    pe0, pe1, pe2 = pos[6, 0], pos[6, 1], pos[6, 2]
    pe_out[0], pe_out[1], pe_out[2] = pe0, pe1, pe2
    for j in range(6):
        c0, c1, c2 = _cross(rot[j, 0, 2], rot[j, 1, 2], rot[j, 2, 2], pe0 - pos[j, 0], pe1 - pos[j, 1], pe2 - pos[j, 2])
        jv_out[0, j], jv_out[1, j], jv_out[2, j] = c0, c1, c2
    return True


# ---------------------------------------------------------------- dynamics
@njit(cache=True)
def _world_inertia_and_com(pv, rot, pos, inertia0, pg):
    """inertia0 (6, 3, 3) = R I_G R^T; pg (6, 3) = centre of mass G_i in frame 0."""
    for b in range(6):
        for a in range(3):
            pg[b, a] = pos[b, a] + rot[b, a, 0] * pv[_COM + 3 * b] + rot[b, a, 1] * pv[_COM + 3 * b + 1] + rot[b, a, 2] * pv[_COM + 3 * b + 2]
        tmp = np.empty((3, 3))  # R I_G
        for a in range(3):
            for c in range(3):
                s = 0.0
                for k in range(3):
                    s += rot[b, a, k] * pv[_ICOM + 9 * b + 3 * k + c]
                tmp[a, c] = s
        for a in range(3):
            for c in range(3):
                s = 0.0
                for k in range(3):
                    s += tmp[a, k] * rot[b, c, k]
                inertia0[b, a, c] = s


@njit(cache=True)
def _inertia_gravity_from_frames(pv, rot, pos, a_out, g_out, want_a, want_g):
    """A(q) (6, 6) with rotor inertia and G(q) (6,) from the frames."""
    inertia0 = np.empty((6, 3, 3))
    pg = np.empty((6, 3))
    _world_inertia_and_com(pv, rot, pos, inertia0, pg)
    if want_a:
        jv = np.empty((6, 3))  # columns of Jv_Gb for the current body
        for i in range(6):
            for j in range(6):
                a_out[i, j] = 0.0
        for b in range(6):
            m = pv[_MASS + b]
            for j in range(b + 1):
                c0, c1, c2 = _cross(rot[j, 0, 2], rot[j, 1, 2], rot[j, 2, 2], pg[b, 0] - pos[j, 0], pg[b, 1] - pos[j, 1], pg[b, 2] - pos[j, 2])
                jv[j, 0], jv[j, 1], jv[j, 2] = c0, c1, c2
            for i in range(b + 1):
                zi0, zi1, zi2 = rot[i, 0, 2], rot[i, 1, 2], rot[i, 2, 2]
                iz0 = inertia0[b, 0, 0] * zi0 + inertia0[b, 0, 1] * zi1 + inertia0[b, 0, 2] * zi2
                iz1 = inertia0[b, 1, 0] * zi0 + inertia0[b, 1, 1] * zi1 + inertia0[b, 1, 2] * zi2
                iz2 = inertia0[b, 2, 0] * zi0 + inertia0[b, 2, 1] * zi1 + inertia0[b, 2, 2] * zi2
                for j in range(i + 1):
                    a_out[i, j] += m * (jv[i, 0] * jv[j, 0] + jv[i, 1] * jv[j, 1] + jv[i, 2] * jv[j, 2]) + (
                        rot[j, 0, 2] * iz0 + rot[j, 1, 2] * iz1 + rot[j, 2, 2] * iz2
                    )
        for i in range(6):
            a_out[i, i] += pv[_REFL + i]
            for j in range(i):
                a_out[j, i] = a_out[i, j]
    if want_g:
        g0, g1, g2 = pv[_GRAV], pv[_GRAV + 1], pv[_GRAV + 2]
        for i in range(6):
            s0 = s1 = s2 = 0.0  # sum_b>=i m_b (G_b - O_i)
            for b in range(i, 6):
                m = pv[_MASS + b]
                s0 += m * (pg[b, 0] - pos[i, 0])
                s1 += m * (pg[b, 1] - pos[i, 1])
                s2 += m * (pg[b, 2] - pos[i, 2])
            c0, c1, c2 = _cross(rot[i, 0, 2], rot[i, 1, 2], rot[i, 2, 2], s0, s1, s2)
            g_out[i] = -(c0 * g0 + c1 * g1 + c2 * g2)


@njit(cache=True)
def _rnea_from_frames(pv, rot, pos, qd, qdd, gravity, tau):
    """Recursive Newton-Euler in frame 0 (as dynamics._rnea): tau (6,), rotor inertia included."""
    inertia0 = np.empty((6, 3, 3))
    pg = np.empty((6, 3))
    _world_inertia_and_com(pv, rot, pos, inertia0, pg)
    forces = np.empty((6, 3))
    moments = np.empty((6, 3))
    cvec = np.empty((6, 3))
    w0 = w1 = w2 = 0.0
    dw0 = dw1 = dw2 = 0.0
    if gravity:
        a0, a1, a2 = -pv[_GRAV], -pv[_GRAV + 1], -pv[_GRAV + 2]
    else:
        a0 = a1 = a2 = 0.0
    pp0 = pp1 = pp2 = 0.0
    for i in range(6):
        z0, z1, z2 = rot[i, 0, 2], rot[i, 1, 2], rot[i, 2, 2]
        l0, l1, l2 = pos[i, 0] - pp0, pos[i, 1] - pp1, pos[i, 2] - pp2
        x0, x1, x2 = _cross(dw0, dw1, dw2, l0, l1, l2)
        y0, y1, y2 = _cross(w0, w1, w2, l0, l1, l2)
        u0, u1, u2 = _cross(w0, w1, w2, y0, y1, y2)
        a0, a1, a2 = a0 + x0 + u0, a1 + x1 + u1, a2 + x2 + u2
        s0, s1, s2 = qd[i] * z0, qd[i] * z1, qd[i] * z2
        v0, v1, v2 = _cross(w0, w1, w2, s0, s1, s2)
        dw0, dw1, dw2 = dw0 + qdd[i] * z0 + v0, dw1 + qdd[i] * z1 + v1, dw2 + qdd[i] * z2 + v2
        w0, w1, w2 = w0 + s0, w1 + s1, w2 + s2
        c0, c1, c2 = pg[i, 0] - pos[i, 0], pg[i, 1] - pos[i, 1], pg[i, 2] - pos[i, 2]
        cvec[i, 0], cvec[i, 1], cvec[i, 2] = c0, c1, c2
        x0, x1, x2 = _cross(dw0, dw1, dw2, c0, c1, c2)
        y0, y1, y2 = _cross(w0, w1, w2, c0, c1, c2)
        u0, u1, u2 = _cross(w0, w1, w2, y0, y1, y2)
        m = pv[_MASS + i]
        forces[i, 0], forces[i, 1], forces[i, 2] = m * (a0 + x0 + u0), m * (a1 + x1 + u1), m * (a2 + x2 + u2)
        iw0 = inertia0[i, 0, 0] * w0 + inertia0[i, 0, 1] * w1 + inertia0[i, 0, 2] * w2
        iw1 = inertia0[i, 1, 0] * w0 + inertia0[i, 1, 1] * w1 + inertia0[i, 1, 2] * w2
        iw2 = inertia0[i, 2, 0] * w0 + inertia0[i, 2, 1] * w1 + inertia0[i, 2, 2] * w2
        k0, k1, k2 = _cross(w0, w1, w2, iw0, iw1, iw2)
        moments[i, 0] = inertia0[i, 0, 0] * dw0 + inertia0[i, 0, 1] * dw1 + inertia0[i, 0, 2] * dw2 + k0
        moments[i, 1] = inertia0[i, 1, 0] * dw0 + inertia0[i, 1, 1] * dw1 + inertia0[i, 1, 2] * dw2 + k1
        moments[i, 2] = inertia0[i, 2, 0] * dw0 + inertia0[i, 2, 1] * dw1 + inertia0[i, 2, 2] * dw2 + k2
        pp0, pp1, pp2 = pos[i, 0], pos[i, 1], pos[i, 2]
    f0 = f1 = f2 = 0.0
    n0 = n1 = n2 = 0.0
    pn0, pn1, pn2 = pos[5, 0], pos[5, 1], pos[5, 2]
    for i in range(5, -1, -1):
        x0, x1, x2 = _cross(cvec[i, 0], cvec[i, 1], cvec[i, 2], forces[i, 0], forces[i, 1], forces[i, 2])
        y0, y1, y2 = _cross(pn0 - pos[i, 0], pn1 - pos[i, 1], pn2 - pos[i, 2], f0, f1, f2)
        n0 = moments[i, 0] + x0 + n0 + y0
        n1 = moments[i, 1] + x1 + n1 + y1
        n2 = moments[i, 2] + x2 + n2 + y2
        f0, f1, f2 = forces[i, 0] + f0, forces[i, 1] + f1, forces[i, 2] + f2
        tau[i] = n0 * rot[i, 0, 2] + n1 * rot[i, 1, 2] + n2 * rot[i, 2, 2] + pv[_REFL + i] * qdd[i]
        pn0, pn1, pn2 = pos[i, 0], pos[i, 1], pos[i, 2]


@njit(cache=True)
def _cholesky_solve(a, b, x):
    """Solve a x = b for SPD a (6, 6) (a is overwritten by its factor); False if not SPD."""
    n = 6
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= a[i, k] * x[k]
        x[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= a[k, i] * x[k]
        x[i] = s / a[i, i]
    return True


@njit(cache=True, inline="always")
def _forward_dynamics_buffers():
    """Scratch for ``_forward_dynamics``: (rot, pos) of ``_frames``, A (6, 6), bias, rhs and a zero qddot (6,)."""
    rot, pos = _frame_buffers()
    return rot, pos, np.empty((6, 6)), np.empty(6), np.empty(6), np.zeros(6)


@njit(cache=True)
def _forward_dynamics(pv, q, qd, tau, qdd_out, buffers):
    """qddot (6,) into qdd_out using ``buffers`` from ``_forward_dynamics_buffers``; False if A is not SPD."""
    rot, pos, a, bias, rhs, zero = buffers
    _frames(pv, q, rot, pos)
    _inertia_gravity_from_frames(pv, rot, pos, a, bias, True, False)
    _rnea_from_frames(pv, rot, pos, qd, zero, True, bias)  # C + G
    for i in range(6):
        rhs[i] = tau[i] - bias[i] - pv[_FV + i] * qd[i]
    return _cholesky_solve(a, rhs, qdd_out)


@njit(cache=True)
def forward_dynamics_one(pv, q, qd, tau, qdd_out):
    """qddot (6,) into qdd_out; False if an input is not finite or A is not SPD."""
    if not (_all_finite(q) and _all_finite(qd) and _all_finite(tau)):
        return False
    return _forward_dynamics(pv, q, qd, tau, qdd_out, _forward_dynamics_buffers())


@njit(cache=True)
def forward_dynamics_batch(pv, q, qd, tau, qdd_out):
    """Rows of (N, 6) inputs; False if some A is not SPD (inputs already validated)."""
    buffers = _forward_dynamics_buffers()
    for n in range(q.shape[0]):
        if not _forward_dynamics(pv, q[n], qd[n], tau[n], qdd_out[n], buffers):
            return False
    return True


@njit(cache=True)
def rk4_one(pv, q, qd, tau, dt, q_out, qd_out):
    """One RK4 step (as integrate.rk4_step) into q_out, qd_out; False on bad input."""
    if not (_all_finite(q) and _all_finite(qd) and _all_finite(tau) and math.isfinite(dt)):
        return False
    buffers = _forward_dynamics_buffers()
    k1v = np.empty(6)
    k2v = np.empty(6)
    k3v = np.empty(6)
    k4v = np.empty(6)
    k2q = np.empty(6)
    k3q = np.empty(6)
    k4q = np.empty(6)
    qs = np.empty(6)
    if not _forward_dynamics(pv, q, qd, tau, k1v, buffers):
        return False
    for i in range(6):
        k2q[i] = qd[i] + 0.5 * dt * k1v[i]
        qs[i] = q[i] + 0.5 * dt * qd[i]
    if not _forward_dynamics(pv, qs, k2q, tau, k2v, buffers):
        return False
    for i in range(6):
        k3q[i] = qd[i] + 0.5 * dt * k2v[i]
        qs[i] = q[i] + 0.5 * dt * k2q[i]
    if not _forward_dynamics(pv, qs, k3q, tau, k3v, buffers):
        return False
    for i in range(6):
        k4q[i] = qd[i] + dt * k3v[i]
        qs[i] = q[i] + dt * k3q[i]
    if not _forward_dynamics(pv, qs, k4q, tau, k4v, buffers):
        return False
    for i in range(6):
        q_out[i] = q[i] + dt / 6.0 * (qd[i] + 2 * k2q[i] + 2 * k3q[i] + k4q[i])
        qd_out[i] = qd[i] + dt / 6.0 * (k1v[i] + 2 * k2v[i] + 2 * k3v[i] + k4v[i])
    return True


@njit(cache=True)
def rk4_period(pv, q, qd, tau, dt, n, q_min, q_max, in_contact, q_out, qd_out, contacts):
    """``n`` RK4 steps (each exactly ``rk4_one``) from (q, qd) (6,) with ``tau`` held, each
    followed by the simulator's hard stops (``hard_stops.apply_hard_stops``, compiled): the
    simulator's period in one call.

    ``in_contact`` (6,) bool is updated in place and each new contact written to ``contacts``
    (6 n, 3) int64 as ``apply_hard_stops`` does, with the step index 1..n. Final state into
    q_out, qd_out. Returns the number of contacts written, or -1 if a step failed (bad
    input, A not SPD; outputs and ``in_contact`` are then unspecified).
    """
    qa = q.copy()
    va = qd.copy()
    m = 0
    for k in range(n):
        if not rk4_one(pv, qa, va, tau, dt, q_out, qd_out):
            return -1
        m = _apply_hard_stops(q_out, qd_out, q_min, q_max, in_contact, contacts, m, k + 1)
        for i in range(6):
            qa[i] = q_out[i]
            va[i] = qd_out[i]
    return m


@njit(cache=True)
def inertia_gravity_batch(pv, q, a_out, g_out, want_a, want_g):
    """A (N, 6, 6) and/or G (N, 6) for validated q (N, 6)."""
    rot, pos = _frame_buffers()
    for n in range(q.shape[0]):
        _frames(pv, q[n], rot, pos)
        _inertia_gravity_from_frames(pv, rot, pos, a_out[n if want_a else 0], g_out[n if want_g else 0], want_a, want_g)


@njit(cache=True)
def rnea_batch(pv, q, qd, qdd, gravity, tau_out):
    """Inverse dynamics (N, 6) for validated (N, 6) inputs, rotor inertia included."""
    rot, pos = _frame_buffers()
    for n in range(q.shape[0]):
        _frames(pv, q[n], rot, pos)
        _rnea_from_frames(pv, rot, pos, qd[n], qdd[n], gravity, tau_out[n])


@njit(cache=True)
def rnea_one(pv, q, qd, qdd, gravity, tau_out):
    """Inverse dynamics ``A(q) qdd + C(q, qd) [+ G(q)]`` (6,) into tau_out for one validated
    state (6,) each, rotor inertia included (no friction): ``rnea_batch`` for one row."""
    rot, pos = _frame_buffers()
    _frames(pv, q, rot, pos)
    _rnea_from_frames(pv, rot, pos, qd, qdd, gravity, tau_out)
