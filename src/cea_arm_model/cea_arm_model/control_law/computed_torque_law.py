"""Computed torque, ``Gamma = A(q) (qddot_d + Kp e + Kd edot) + C(q, qdot) + G(q) + Fv qdot``,
saturated: the reference (``computed_torque``), its compiled per-update form
(``computed_torque_update``, built by ``computed_torque_kernel``) and the controller's
per-update object ``ComputedTorqueLaw`` (with the controller's nominal model).

e = q_d - q, edot = qdot_d - qdot; gains Kp [1/s^2], Kd [1/s] act on accelerations, so with an
exact model each joint's error obeys ``edd + Kd ed + Kp e = 0``.
"""

from __future__ import annotations

import numpy as np

from .. import backend
from ..dynamics import coriolis_torque, inertia_and_gravity
from ..params import ArmParams
from ..polynomial import evaluate_polynomial
from .common import LawOutput, _KernelArray, check_gains, check_limits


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


class ComputedTorqueLaw:
    """Computed torque with the model ``params`` (the controller's, nominal), saturated at
    ``torque_limits``: kp (6,) >= 0 [1/s^2], kd (6,) >= 0 [1/s], torque_limits (6,) > 0 [N m].
    Same interface as ``PdGravityLaw``.
    """

    name = "computed_torque"
    kp, kd, torque_limits = _KernelArray(), _KernelArray(), _KernelArray()

    def __init__(self, params: ArmParams, kp, kd, torque_limits):
        self.params = params
        self.kp = check_gains(kp, "computed_torque_kp")
        self.kd = check_gains(kd, "computed_torque_kd")
        self.torque_limits = check_limits(torque_limits, "torque_limits")
        self._friction = backend.kernel_array(np.array(params.viscous_friction))
        self._kernel = computed_torque_kernel()  # None without numba: the numpy reference below
        fast = backend.kernels()
        self._packed = backend.kernel_array(fast.pack(params)) if fast is not None else None
        self._scratch = np.zeros((2, 6))
        self.update(np.zeros((2, 6)), np.zeros((6, 6)), 0.0, np.zeros((4, 6)))  # first call: load the kernels now

    def update(self, state: np.ndarray, coeffs: np.ndarray, t: float, out: np.ndarray) -> int:
        """As ``PdGravityLaw.update``, with qddot_d fed forward through the model."""
        if self._kernel is not None:
            k = backend.kernel_array
            return self._kernel(self._packed, k(state), k(coeffs), float(t), self._kp, self._kd, self._friction,
                                self._torque_limits, out, self._scratch)
        des = evaluate_polynomial(coeffs, t)
        res = self.evaluate(state[0], state[1], des.q, des.qdot, des.qddot)
        out[0], out[1], out[2], out[3] = res.torque, des.q - state[0], des.qdot - state[1], res.saturated
        return int(res.saturated.sum())

    def evaluate(self, q, qdot, q_des, qdot_des, qddot_des) -> LawOutput:
        """Torque for measured (q, qdot) and desired (q_des, qdot_des, qddot_des), each (6,) (numpy reference)."""
        inertia, gravity = inertia_and_gravity(self.params, q)
        bias = coriolis_torque(self.params, q, qdot) + gravity + self._friction * np.asarray(qdot, dtype=float)
        torque, saturated = computed_torque(q, qdot, q_des, qdot_des, qddot_des, inertia, bias, self.kp, self.kd,
                                            self.torque_limits)
        return LawOutput(torque=torque, saturated=saturated)
