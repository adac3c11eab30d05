"""PD + gravity, ``Gamma = Kp (q_d - q) + Kd (qdot_d - qdot) + G(q)``, saturated: the reference
(``pd_gravity_torque``), its compiled per-update form (``pd_gravity_update``, built by
``update_kernel``) and the controller's per-update object ``PdGravityLaw``.

Torques [N m] at the joints, gains Kp [N m/rad], Kd [N m s/rad], all (6,) in the arm's joint
order; G(q) from ``dynamics.gravity_torque`` (``gravity_function``: the compiled path).
"""

from __future__ import annotations

import numpy as np

from .. import backend
from ..dynamics import gravity_torque
from ..params import ArmParams
from ..polynomial import evaluate_polynomial
from .common import LawOutput, _KernelArray, check_gains, check_limits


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


def gravity_function(params: ArmParams):
    """A callable ``q (6,) finite float64 -> G(q) (6,)`` [N m] from cea_arm_model.

    The array returned may be a buffer reused by the next call (copy it to keep it).

    With numba (``cea_arm_model.backend.kernels()``) it calls the model's compiled G(q)
    kernel on preallocated buffers, skipping ``gravity_torque``'s input checks (the
    controller checks states itself) and its allocations; without numba it is
    ``gravity_torque``. The first call is made here, so that compiling or loading the
    kernel does not fall on the first control update.
    """
    fast = backend.kernels()
    if fast is None:
        fn = lambda q: gravity_torque(params, q)  # noqa: E731
    else:
        packed = fast.pack(params)
        q_buf = np.zeros((1, 6))
        a_unused = np.empty((1, 6, 6))
        g_buf = np.empty((1, 6))
        kernel = fast.inertia_gravity_batch

        def fn(q):
            q_buf[0] = q
            kernel(packed, q_buf, a_unused, g_buf, False, True)
            return g_buf[0]
    fn(np.zeros(6))
    return fn


class PdGravityLaw:
    """PD on the joint error plus gravity compensation, saturated at ``torque_limits``.

    kp, kd: (6,) >= 0; torque_limits: (6,) > 0 [N m]; gravity: callable q -> G(q).
    """

    name = "pd_gravity"
    kp, kd, torque_limits = _KernelArray(), _KernelArray(), _KernelArray()

    def __init__(self, kp, kd, torque_limits, gravity):
        self.kp = check_gains(kp, "kp")
        self.kd = check_gains(kd, "kd")
        self.torque_limits = check_limits(torque_limits, "torque_limits")
        self.gravity = gravity
        self._kernel = update_kernel()  # None without numba: the numpy reference below

    def update(self, state: np.ndarray, coeffs: np.ndarray, t: float, out: np.ndarray) -> int:
        """The controller's fast path: ``out`` (4, 6) = torque, q_d - q, qdot_d - qdot,
        saturated (1.0/0.0), with (q_d, qdot_d) the polynomial ``coeffs`` (6, 6) at ``t`` [s]
        and state (2, 6) = (q, qdot). The compiled ``control_law.update_kernel()`` when numba
        is available; returns the number of saturated joints.
        """
        gravity = self.gravity(state[0])
        if self._kernel is not None:
            k = backend.kernel_array
            return self._kernel(k(state), k(coeffs), float(t), k(gravity), self._kp, self._kd, self._torque_limits,
                                out)
        des = evaluate_polynomial(coeffs, t)
        res = self.evaluate(state[0], state[1], des.q, des.qdot, gravity=gravity)
        out[0], out[1], out[2], out[3] = res.torque, des.q - state[0], des.qdot - state[1], res.saturated
        return int(res.saturated.sum())

    def evaluate(self, q, qdot, q_des, qdot_des, gravity=None) -> LawOutput:
        """Torque for measured (q, qdot) and desired (q_des, qdot_des), each (6,) (numpy).

        ``gravity``: G(q) if already computed.
        """
        g = self.gravity(q) if gravity is None else gravity
        torque, saturated = pd_gravity_torque(q, qdot, q_des, qdot_des, g, self.kp, self.kd, self.torque_limits)
        return LawOutput(torque=torque, saturated=saturated)
