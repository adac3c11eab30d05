"""Dynamic model: ``A(q) qddot + C(q, qdot) + G(q) + Fv qdot = Gamma``.

A(q) includes the reflected rotor inertia ``Jm r_red^2`` on its diagonal. Every
function is vectorised: ``q`` of shape (6,) or (N, 6) [rad], velocities [rad/s],
accelerations [rad/s^2], torques [N m] at the joints (after the gears).

When numba is available the public functions run the compiled kernels of ``fast``
(same formulas); the numpy functions here (``_mass_and_gravity``, ``_rnea``) are the
fallback and the reference the kernels are tested against.
"""

from __future__ import annotations

import numpy as np

from . import backend
from .checks import joint_array, matching_batch
from .kinematics import _link_frames, com_jacobians_from_frames, cross3
from .params import ArmParams

_CHUNK = 8192  # configurations per vectorised block (keeps temporaries in cache)


def _world_inertia(params: ArmParams, frames: np.ndarray) -> np.ndarray:
    """Body tensors about G_i in frame 0, (N, 6, 3, 3)."""
    rot = frames[:, :6, :3, :3]
    return rot @ params.inertia_com[None] @ np.swapaxes(rot, -1, -2)


def _mass_and_gravity(params: ArmParams, q: np.ndarray, want_a=True, want_g=True):
    frames = _link_frames(params, q)
    jv, jw = com_jacobians_from_frames(params, frames)
    a = g = None
    if want_a:
        inertia0 = _world_inertia(params, frames)
        n = q.shape[0]
        jvm = (jv * np.sqrt(params.mass)[None, :, None, None]).reshape(n, 18, 6)  # masses > 0
        a = np.swapaxes(jvm, 1, 2) @ jvm  # sum_b m_b Jv_b^T Jv_b
        a += np.swapaxes(jw.reshape(n, 18, 6), 1, 2) @ (inertia0 @ jw).reshape(n, 18, 6)
        a[:, np.arange(6), np.arange(6)] += params.reflected_inertia
    if want_g:
        g = -np.einsum("b,nbi->ni", params.mass, np.einsum("nbki,k->nbi", jv, params.gravity))
    return a, g


def _chunked(fn, q: np.ndarray):
    """Apply ``fn`` to blocks of ``q`` (N, 6) and concatenate each of its outputs (a tuple;
    an output that is None stays None)."""
    if q.shape[0] <= _CHUNK:
        return fn(q)
    parts = [fn(q[i : i + _CHUNK]) for i in range(0, q.shape[0], _CHUNK)]
    return tuple(None if out is None else np.concatenate([p[k] for p in parts]) for k, out in enumerate(parts[0]))


def _fast_inertia_gravity(params: ArmParams, qa: np.ndarray, want_a: bool, want_g: bool):
    """A (N, 6, 6) / G (N, 6) by the numba kernel, or None without numba."""
    fast = backend.kernels()
    if fast is None:
        return None
    n = qa.shape[0]
    a = np.empty((n if want_a else 1, 6, 6))
    g = np.empty((n if want_g else 1, 6))
    fast.inertia_gravity_batch(fast.pack(params), np.ascontiguousarray(qa), a, g, want_a, want_g)
    return (a if want_a else None), (g if want_g else None)


def _inertia_gravity(params: ArmParams, q, want_a: bool, want_g: bool):
    """(A(q), G(q)) as wanted, shapes (6, 6) and (6,) [batch]; None for the one not wanted."""
    qa, batched = joint_array(q)
    out = _fast_inertia_gravity(params, qa, want_a, want_g)
    if out is None:
        out = _chunked(lambda x: _mass_and_gravity(params, x, want_a=want_a, want_g=want_g), qa)
    a, g = out
    if batched:
        return a, g
    return (None if a is None else a[0]), (None if g is None else g[0])


def inertia_matrix(params: ArmParams, q) -> np.ndarray:
    """A(q) [kg m^2], (6, 6) [batch], symmetric positive definite, with rotor inertia.

    ``sum_i m_i Jv_Gi^T Jv_Gi + Jw_i^T (R_0i I_Gi R_0i^T) Jw_i + diag(Jm r_red^2)``.
    """
    return _inertia_gravity(params, q, True, False)[0]


def gravity_torque(params: ArmParams, q) -> np.ndarray:
    """G(q) = -sum_i m_i Jv_Gi^T g [N m], (6,) [batch]."""
    return _inertia_gravity(params, q, False, True)[1]


def inertia_and_gravity(params: ArmParams, q) -> tuple[np.ndarray, np.ndarray]:
    """(A(q), G(q)) in one pass, shapes (6, 6) and (6,) [batch]."""
    return _inertia_gravity(params, q, True, True)


def _rnea(params: ArmParams, q, qd, qdd, gravity: bool) -> np.ndarray:
    """Recursive Newton-Euler in frame 0 for arrays (N, 6); joint torques (N, 6)."""
    frames = _link_frames(params, q)
    n = q.shape[0]
    z = frames[:, :6, :3, 2]
    p = frames[:, :6, :3, 3]
    rot = frames[:, :6, :3, :3]
    c = np.einsum("nbij,bj->nbi", rot, params.com)  # O_i G_i in frame 0
    inertia0 = _world_inertia(params, frames)

    w_prev = np.zeros((n, 3))
    dw_prev = np.zeros((n, 3))
    a_prev = np.broadcast_to(-params.gravity if gravity else np.zeros(3), (n, 3))
    p_prev = np.zeros((n, 3))
    forces = np.empty((n, 6, 3))
    moments = np.empty((n, 6, 3))
    for i in range(6):
        lever = p[:, i] - p_prev
        a_i = a_prev + cross3(dw_prev, lever) + cross3(w_prev, cross3(w_prev, lever))
        spin = qd[:, i, None] * z[:, i]
        w_i = w_prev + spin
        dw_i = dw_prev + qdd[:, i, None] * z[:, i] + cross3(w_prev, spin)
        a_g = a_i + cross3(dw_i, c[:, i]) + cross3(w_i, cross3(w_i, c[:, i]))
        forces[:, i] = params.mass[i] * a_g
        iw = np.einsum("nij,nj->ni", inertia0[:, i], w_i)
        moments[:, i] = np.einsum("nij,nj->ni", inertia0[:, i], dw_i) + cross3(w_i, iw)
        w_prev, dw_prev, a_prev, p_prev = w_i, dw_i, a_i, p[:, i]

    tau = np.empty((n, 6))
    f_next = np.zeros((n, 3))
    n_next = np.zeros((n, 3))
    p_next = p[:, 5]
    for i in range(5, -1, -1):
        f_i = forces[:, i] + f_next
        n_i = moments[:, i] + cross3(c[:, i], forces[:, i]) + n_next + cross3(p_next - p[:, i], f_next)
        tau[:, i] = np.einsum("ni,ni->n", n_i, z[:, i])
        f_next, n_next, p_next = f_i, n_i, p[:, i]
    return tau + params.reflected_inertia * qdd


def _inverse_dynamics(params: ArmParams, q, qd, qdd, gravity: bool) -> np.ndarray:
    """RNEA for validated (N, 6) arrays by the numba kernel when available, else numpy."""
    fast = backend.kernels()
    if fast is None:
        return _rnea(params, q, qd, qdd, gravity)
    tau = np.empty(q.shape)
    c = np.ascontiguousarray
    fast.rnea_batch(fast.pack(params), c(q), c(qd), c(qdd), gravity, tau)
    return tau


def _states(q, qdot, qddot=None, third: str = "qddot"):
    """Validate (q, qdot[, third]) and broadcast them to one batch (N, 6); ``third`` names
    the optional third array in error messages ("qddot" or "tau")."""
    qa, batched = joint_array(q, "q")
    qda, bd = joint_array(qdot, "qdot")
    qda = matching_batch(qa, qda, "qdot")
    out = [qa, qda]
    if qddot is not None:
        qdda, bdd = joint_array(qddot, third)
        out.append(matching_batch(qa, qdda, third))
        bd = bd or bdd
    n = max(a.shape[0] for a in out)
    out = [np.broadcast_to(a, (n, 6)) for a in out]
    return out, batched or bd


def inverse_dynamics(params: ArmParams, q, qdot, qddot, *, gravity: bool = True) -> np.ndarray:
    """``A(q) qddot + C(q, qdot) [+ G(q)]`` by recursive Newton-Euler [N m], (6,) [batch].

    Viscous friction is not included (see ``friction_torque``).
    """
    (qa, qda, qdda), batched = _states(q, qdot, qddot)
    tau = _inverse_dynamics(params, qa, qda, qdda, gravity)
    return tau if batched else tau[0]


def coriolis_torque(params: ArmParams, q, qdot) -> np.ndarray:
    """C(q, qdot) [N m]: Coriolis and centrifugal torques, no gravity, no friction [batch]."""
    (qa, qda), batched = _states(q, qdot)
    tau = _inverse_dynamics(params, qa, qda, np.zeros_like(qa), gravity=False)
    return tau if batched else tau[0]


def friction_torque(params: ArmParams, qdot) -> np.ndarray:
    """Viscous friction ``Fv qdot`` [N m], (6,) [batch]."""
    qda, _ = joint_array(qdot, "qdot")
    out = params.viscous_friction * qda
    return out if np.ndim(qdot) == 2 else out[0]


def _forward_dynamics_numpy(params: ArmParams, qa, qda, ta) -> np.ndarray:
    """The numpy forward dynamics for validated (N, 6) arrays: qddot (N, 6)."""
    a, g = _mass_and_gravity(params, qa)
    bias = _rnea(params, qa, qda, np.zeros_like(qa), gravity=False) + g
    rhs = ta - bias - params.viscous_friction * qda
    return np.linalg.solve(a, rhs[..., None])[..., 0]


def forward_dynamics(params: ArmParams, q, qdot, tau) -> np.ndarray:
    """qddot = A^-1 (tau - C - G - Fv qdot) [rad/s^2], (6,) [batch]."""
    fast = backend.kernels()
    if fast is not None and backend.is_state(q) and backend.is_state(qdot) and backend.is_state(tau):
        qdd = np.empty(6)
        if fast.forward_dynamics_one(fast.pack(params), q, qdot, tau, qdd):
            return qdd
        # not finite (or A not SPD): the validating path below names the problem
    (qa, qda, ta), batched = _states(q, qdot, tau, "tau")
    qdd = None
    if fast is not None:
        qdd = np.empty(qa.shape)
        c = np.ascontiguousarray
        if not fast.forward_dynamics_batch(fast.pack(params), c(qa), c(qda), c(ta), qdd):
            qdd = None
    if qdd is None:
        qdd = _forward_dynamics_numpy(params, qa, qda, ta)
    return qdd if batched else qdd[0]
