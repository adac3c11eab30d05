"""The controller's laws (PD + gravity, computed torque): gains, limits, per-update fast paths.

No ROS here. The law itself, ``Gamma = Kp (q_d - q) + Kd (qdot_d - qdot) + G(q)`` saturated
at the torque limits, is ``cea_arm_model.control_law.pd_gravity_torque``; the per-update
kernel is its compiled fast path ``cea_arm_model.control_law.update_kernel()``. Torques
[N m] at the joints, gains Kp [N m/rad], Kd [N m s/rad], all (6,) in the arm's joint order.
G(q) comes from ``cea_arm_model.gravity_torque``.

``ComputedTorqueLaw`` runs ``cea_arm_model.control_law.computed_torque``
(``A(q) (qddot_d + Kp e + Kd edot) + C(q, qdot) + G(q) + Fv qdot``, gains Kp [1/s^2],
Kd [1/s]) through its compiled per-update form ``computed_torque_kernel()``, with the
controller's (nominal) model. ``make_law`` builds the one the ``law`` parameter names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cea_arm_model import ArmParams, backend, coriolis_torque, gravity_torque, inertia_and_gravity
from cea_arm_model.checks import joint_vector
from cea_arm_model.control_law import (
    check_law,
    computed_torque,
    computed_torque_kernel,
    pd_gravity_torque,
    update_kernel,
)
from cea_arm_model.polynomial import evaluate_polynomial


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


@dataclass
class LawOutput:
    """One evaluation: torque after saturation (6,) [N m] and the mask of saturated joints (6,) bool."""

    torque: np.ndarray
    saturated: np.ndarray


class _KernelArray:
    """A law attribute stored as ``backend.kernel_array(value)`` whenever it is set (at
    construction, or by the controller's parameter changes), so that the per-update kernel
    call passes it as it is; read back as ``obj.<name>`` or, on the hot path, ``obj._<name>``."""

    def __set_name__(self, owner, name):
        self.stored = "_" + name

    def __get__(self, obj, objtype=None):
        return self if obj is None else getattr(obj, self.stored)

    def __set__(self, obj, value):
        setattr(obj, self.stored, backend.kernel_array(value))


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


def make_law(law: str, params: ArmParams, values: dict):
    """The controller's law named ``law`` ("pd_gravity" or "computed_torque") from its parameter
    ``values`` (kp, kd or computed_torque_kp, computed_torque_kd; torque_limits)."""
    check_law(law)
    if law == "computed_torque":
        return ComputedTorqueLaw(params, values["computed_torque_kp"], values["computed_torque_kd"],
                                 values["torque_limits"])
    return PdGravityLaw(values["kp"], values["kd"], values["torque_limits"], gravity_function(params))


def check_gains(values, name: str) -> np.ndarray:
    """6 finite gains >= 0, or ValueError naming ``name``."""
    arr = joint_vector(values, name)
    if np.any(arr < 0):
        raise ValueError(f"{name}: every gain must be >= 0, got {arr.tolist()}")
    return arr


def check_limits(values, name: str) -> np.ndarray:
    """6 finite limits > 0, or ValueError naming ``name``."""
    arr = joint_vector(values, name)
    if np.any(arr <= 0):
        raise ValueError(f"{name}: every limit must be > 0, got {arr.tolist()}")
    return arr
