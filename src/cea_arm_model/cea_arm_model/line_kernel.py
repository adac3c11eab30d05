"""Compiled inner loop of the closed-loop Cartesian line planner (numba).

``closed_loop_line`` runs the same per-sample algorithm as the numpy path of
``cartesian.plan_cartesian_line`` (see there for the equations), with p_0E and Jv from
``fast.position_and_jv`` and the pseudo-inverse ``Jv^T (Jv Jv^T)^-1`` by a 3 x 3
adjugate, so one sample costs about a microsecond. ``kernel()`` compiles it on first
use (cached on disk) and returns None when numba is missing or disabled
(``CEA_ARM_MODEL_NUMBA=0``, see ``backend``); callers then use the numpy path. The two
paths are checked against each other in the tests.

Status codes returned by the loop: 0 done, 1 refinement did not converge,
2 singular Jv Jv^T, 3 non-finite values.
"""

from __future__ import annotations

import numpy as np

from . import backend

DONE, NOT_CONVERGED, SINGULAR, NOT_FINITE = 0, 1, 2, 3
#: det(Jv Jv^T) below this [m^6] is treated as a singular configuration.
SINGULAR_DET = 1e-12

_position_and_jv = None  # fast.position_and_jv once compiled (a global the kernel calls)


def _pinv_times(jv, v, out):
    """out (6,) = Jv^T (Jv Jv^T)^-1 v for v (3,); returns det(Jv Jv^T) (<= SINGULAR_DET: out untouched)."""
    m = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            s = 0.0
            for j in range(6):
                s += jv[a, j] * jv[b, j]
            m[a, b] = s
    c00 = m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]
    c01 = m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]
    c02 = m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]
    det = m[0, 0] * c00 + m[0, 1] * c01 + m[0, 2] * c02
    if not det > SINGULAR_DET:
        return det
    c11 = m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]
    c12 = m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]
    c22 = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    # m is symmetric, so its adjugate is too
    y0 = (c00 * v[0] + c01 * v[1] + c02 * v[2]) / det
    y1 = (c01 * v[0] + c11 * v[1] + c12 * v[2]) / det
    y2 = (c02 * v[0] + c12 * v[1] + c22 * v[2]) / det
    for j in range(6):
        out[j] = jv[0, j] * y0 + jv[1, j] * y1 + jv[2, j] * y2
    return det


def _closed_loop_line(pv, q_mid, q_range, x_des, xdot_des, null_weight, q_start,
                      sample_period, gain_alpha, feedback_gain, refine_tol, max_refine_iter,
                      q_out, qdot_out, x_out):
    """Plan the line sample by sample; fills q_out, qdot_out (M, 6), x_out (M, 3).

    null_weight (M,) scales the null-space task per sample (1 at cruise speed, 0 at rest).
    Returns (status, samples filled, refinement iterations in total).
    """
    n_samples = x_des.shape[0]
    q = q_start.copy()
    pos = np.empty(3)
    jv = np.empty((3, 6))
    e = np.empty(3)
    v = np.empty(3)
    dq = np.empty(6)
    z = np.empty(6)
    jz = np.empty(3)
    task = np.empty(6)
    proj = np.empty(6)
    if not _position_and_jv(pv, q, pos, jv):
        return NOT_FINITE, 0, 0
    total_refine = 0
    for k in range(n_samples):
        # per-sample refinement: minimum-norm corrections J# e, orthogonal to the null space
        it = 0
        while True:
            for a in range(3):
                e[a] = x_des[k, a] - pos[a]
            err = np.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
            if not np.isfinite(err):
                return NOT_FINITE, k, total_refine
            if err < refine_tol:
                break
            if it >= max_refine_iter:
                return NOT_CONVERGED, k, total_refine
            if not _pinv_times(jv, e, dq) > SINGULAR_DET:
                return SINGULAR, k, total_refine
            for j in range(6):
                q[j] += dq[j]
            if not _position_and_jv(pv, q, pos, jv):
                return NOT_FINITE, k, total_refine
            it += 1
        total_refine += it
        # closed-loop rate at the current configuration
        for a in range(3):
            v[a] = xdot_des[k, a] + feedback_gain * e[a]
        if not _pinv_times(jv, v, task) > SINGULAR_DET:
            return SINGULAR, k, total_refine
        for j in range(6):
            z[j] = -gain_alpha * null_weight[k] * 2.0 * (q[j] - q_mid[j]) / (q_range[j] * q_range[j])
        for a in range(3):
            s = 0.0
            for j in range(6):
                s += jv[a, j] * z[j]
            jz[a] = s
        _pinv_times(jv, jz, proj)
        for j in range(6):
            q_out[k, j] = q[j]
            qdot_out[k, j] = task[j] + z[j] - proj[j]
        for a in range(3):
            x_out[k, a] = pos[a]
        if k + 1 < n_samples:
            for j in range(6):
                q[j] += sample_period * qdot_out[k, j]
            if not _position_and_jv(pv, q, pos, jv):
                return NOT_FINITE, k + 1, total_refine
    return DONE, n_samples, total_refine


def _build_kernel(fast, njit):
    """The compiled ``_closed_loop_line(pv, ...)`` (pv = ``fast.pack(params)``), or None."""
    global _position_and_jv, _pinv_times
    _position_and_jv = fast.position_and_jv
    _pinv_times = njit(_pinv_times)
    return njit(_closed_loop_line)


kernel = backend.LazyKernel(_build_kernel)
