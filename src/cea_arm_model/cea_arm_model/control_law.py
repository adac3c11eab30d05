"""The joint control laws: the report's PD + gravity and computed torque, both saturated.

PD + gravity, ``Gamma = Kp (q_d - q) + Kd (qdot_d - qdot) + G(q)``:

``pd_gravity_torque`` is the reference: torques [N m] at the joints, gains Kp [N m/rad],
Kd [N m s/rad], G(q) [N m] given by the caller (``cea_arm_model.gravity_torque``), the
result clipped to +-``torque_limit``. It is written with numpy ufuncs only, so it takes
arrays (6,) or (N, 6) and, compiled, scalars: the controller's per-update kernel
(``update_kernel``) applies this same function joint by joint. The closed-loop runs
(``control_design.law_torque``) and the controller node both use it.

Computed torque, ``Gamma = A(q) (qddot_d + Kp e + Kd edot) + C(q, qdot) + G(q) + Fv qdot``
with e = q_d - q, edot = qdot_d - qdot: ``computed_torque`` is the reference (A(q) with the
reflected rotor inertia, as ``dynamics.inertia_matrix`` gives it, and the bias
C + G + Fv qdot given by the caller); gains Kp [1/s^2], Kd [1/s] act on accelerations, so
with an exact model each joint's error obeys ``edd + Kd ed + Kp e = 0``. Its per-update
form ``computed_torque_update`` (compiled by ``computed_torque_kernel``) gets
A v + C + G from one recursive Newton-Euler pass with the acceleration v = qddot_d + Kp e +
Kd edot (the same quantity, without forming A).
"""

from __future__ import annotations

import numpy as np

from . import backend


def pd_gravity_torque(q, qdot, q_des, qdot_des, gravity, kp, kd, torque_limit):
    """(torque, saturated): ``Kp (q_des - q) + Kd (qdot_des - qdot) + gravity`` clipped to
    +-torque_limit, and where it was clipped (bool).

    All arguments broadcast together (joint vectors (6,), batches (N, 6), or scalars for one
    joint) [rad, rad/s, N m, N m/rad, N m s/rad, N m]; ``torque_limit`` = inf disables the
    saturation.
    """
    torque = kp * (q_des - q)
    torque += kd * (qdot_des - qdot)
    torque += gravity
    saturated = np.abs(torque) > torque_limit
    return np.minimum(np.maximum(torque, -torque_limit), torque_limit), saturated


def pd_gravity_update(state, coeffs, t, gravity, kp, kd, torque_limit, out):
    """The controller's per-update arithmetic in one pass over the joints (no temporaries).

    state (2, 6): q [rad], qdot [rad/s]; coeffs (6, 6): the desired segment polynomial
    (rows: powers of t, columns: joints, as ``polynomial.evaluate_polynomial`` takes it);
    t [s] into it; gravity (6,) G(q) [N m]; kp, kd, torque_limit (6,).

    Writes out (4, 6): torque after saturation [N m], q_d - q, qdot_d - qdot, 1.0 where
    saturated; returns the number of saturated joints. q_d, qdot_d by Horner's rule, the
    torque by ``pd_gravity_torque`` on each joint.
    """
    n_saturated = 0
    for j in range(state.shape[1]):
        c0, c1, c2, c3, c4, c5 = coeffs[0, j], coeffs[1, j], coeffs[2, j], coeffs[3, j], coeffs[4, j], coeffs[5, j]
        q_des = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))))
        qdot_des = c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)))
        torque, saturated = _joint_law(state[0, j], state[1, j], q_des, qdot_des, gravity[j], kp[j], kd[j],
                                       torque_limit[j])
        if saturated:
            n_saturated += 1
        out[0, j] = torque
        out[1, j] = q_des - state[0, j]
        out[2, j] = qdot_des - state[1, j]
        out[3, j] = 1.0 if saturated else 0.0
    return n_saturated


# pd_gravity_torque as pd_gravity_update calls it: compiled with it by update_kernel().
_joint_law = pd_gravity_torque


def _build_update_kernel(fast, njit):
    """``pd_gravity_update`` compiled with numba (cached on disk), or None without numba
    (or with ``CEA_ARM_MODEL_NUMBA=0``, see ``backend``): then use the numpy reference.

    The first call compiles it (or loads it from the cache) and runs it once, so that this
    cost does not fall on a control update.
    """
    global _joint_law
    _joint_law = njit(pd_gravity_torque)
    kernel = njit(pd_gravity_update)
    z = np.zeros(6)
    kernel(np.zeros((2, 6)), np.zeros((6, 6)), 0.0, z, z, z, np.ones(6), np.zeros((4, 6)))
    return kernel


update_kernel = backend.LazyKernel(_build_update_kernel)


#: The control laws the controller can run (its ``law`` parameter).
LAWS = ("pd_gravity", "computed_torque")


def check_law(law) -> str:
    """``law`` if it is one of LAWS, else ValueError naming the choices."""
    if law not in LAWS:
        raise ValueError(f"law: must be one of {list(LAWS)}, got {law!r}")
    return law


def computed_torque(q, qdot, q_des, qdot_des, qddot_des, inertia, bias, kp, kd, torque_limit):
    """(torque, saturated): ``inertia @ (qddot_des + Kp (q_des - q) + Kd (qdot_des - qdot)) + bias``
    clipped to +-torque_limit, and where it was clipped (bool).

    q, qdot, q_des, qdot_des, qddot_des (..., 6) [rad, rad/s, rad/s^2]; inertia (..., 6, 6)
    A(q) [kg m^2] with the rotor inertia; bias (..., 6) = C(q, qdot) + G(q) + Fv qdot [N m];
    kp [1/s^2], kd [1/s], torque_limit [N m] (6,) (inf disables the saturation).
    """
    accel = qddot_des + kp * (q_des - q) + kd * (qdot_des - qdot)
    torque = np.einsum("...ij,...j->...i", inertia, accel) + bias
    saturated = np.abs(torque) > torque_limit
    return np.minimum(np.maximum(torque, -torque_limit), torque_limit), saturated


def computed_torque_update(pv, state, coeffs, t, kp, kd, friction, torque_limit, out, scratch):
    """The computed-torque controller's per-update arithmetic (compiled by ``computed_torque_kernel``).

    pv: the packed model (``fast.pack``); state (2, 6): q [rad], qdot [rad/s]; coeffs (6, 6):
    the desired segment polynomial (as ``pd_gravity_update``); t [s] into it; kp [1/s^2],
    kd [1/s], friction Fv [N m s/rad], torque_limit [N m] (6,); scratch (2, 6) work space.

    Writes out (4, 6) as ``pd_gravity_update`` does: torque after saturation [N m], q_d - q,
    qdot_d - qdot, 1.0 where saturated; returns the number of saturated joints. q_d, qdot_d,
    qddot_d by Horner's rule; A(q) v + C(q, qdot) + G(q) by one Newton-Euler pass
    (``fast.rnea_one``) with v = qddot_d + Kp e + Kd edot; then + Fv qdot and the clipping.
    """
    q = state[0]
    qd = state[1]
    accel = scratch[0]
    torque = scratch[1]
    for j in range(state.shape[1]):
        c0, c1, c2, c3, c4, c5 = coeffs[0, j], coeffs[1, j], coeffs[2, j], coeffs[3, j], coeffs[4, j], coeffs[5, j]
        q_des = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))))
        qdot_des = c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)))
        qddot_des = 2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5))
        e = q_des - q[j]
        ed = qdot_des - qd[j]
        out[1, j] = e
        out[2, j] = ed
        accel[j] = qddot_des + kp[j] * e + kd[j] * ed
    _rnea_one(pv, q, qd, accel, True, torque)
    n_saturated = 0
    for j in range(state.shape[1]):
        tau = torque[j] + friction[j] * qd[j]
        lim = torque_limit[j]
        if abs(tau) > lim:
            n_saturated += 1
            out[3, j] = 1.0
            tau = lim if tau > 0 else -lim
        else:
            out[3, j] = 0.0
        out[0, j] = tau
    return n_saturated


# fast.rnea_one as computed_torque_update calls it: set (and compiled with it) by computed_torque_kernel().
_rnea_one = None


def _build_computed_torque_kernel(fast, njit):
    """``computed_torque_update`` compiled with numba (cached on disk), or None without numba
    (then use the numpy reference ``computed_torque``). The first call compiles it (or loads it
    from the cache) and runs it once, as ``update_kernel`` does.
    """
    global _rnea_one
    _rnea_one = fast.rnea_one
    kernel = njit(computed_torque_update)
    z = np.zeros(6)
    pv = np.zeros(fast.PACKED_SIZE)
    kernel(pv, np.zeros((2, 6)), np.zeros((6, 6)), 0.0, z, z, z, np.ones(6), np.zeros((4, 6)), np.zeros((2, 6)))
    return kernel


computed_torque_kernel = backend.LazyKernel(_build_computed_torque_kernel)
