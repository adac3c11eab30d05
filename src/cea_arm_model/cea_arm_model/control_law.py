"""The report's joint control law, ``Gamma = Kp (q_d - q) + Kd (qdot_d - qdot) + G(q)``, saturated.

``pd_gravity_torque`` is the reference: torques [N m] at the joints, gains Kp [N m/rad],
Kd [N m s/rad], G(q) [N m] given by the caller (``cea_arm_model.gravity_torque``), the
result clipped to +-``torque_limit``. It is written with numpy ufuncs only, so it takes
arrays (6,) or (N, 6) and, compiled, scalars: the controller's per-update kernel
(``update_kernel``) applies this same function joint by joint. The gain design's tracking
runs (``control_design.simulate_tracking``) and the controller node both use it.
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


# pd_gravity_torque as pd_gravity_update calls it: compiled with it in update_kernel().
_joint_law = pd_gravity_torque
_UNSET = object()
_kernel = _UNSET


def update_kernel():
    """``pd_gravity_update`` compiled with numba (cached on disk), or None without numba
    (or with ``CEA_ARM_MODEL_NUMBA=0``, see ``backend``): then use the numpy reference.

    The first call compiles it (or loads it from the cache) and runs it once, so that this
    cost does not fall on a control update.
    """
    global _kernel, _joint_law
    if _kernel is _UNSET:
        if backend.kernels() is None:
            _kernel = None
        else:
            import numba

            _joint_law = numba.njit(cache=True)(pd_gravity_torque)
            kernel = numba.njit(cache=True)(pd_gravity_update)
            z = np.zeros(6)
            kernel(np.zeros((2, 6)), np.zeros((6, 6)), 0.0, z, z, z, np.ones(6), np.zeros((4, 6)))
            _kernel = kernel
    return _kernel
