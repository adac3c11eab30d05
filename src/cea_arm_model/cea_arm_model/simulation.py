"""The simulator's core, without ROS: arm state, command checking, saturation, hard stops, brakes.

``ArmSimulation`` holds the state ``(q, qdot)`` [rad, rad/s] of one arm and advances it by
one publish period at a time: ``substeps`` physics steps of ``cea_arm_model.rk4_step``
(classical RK4 of the full dynamics A, C, G and viscous friction, torque held over the
period). With numba the whole period, hard stops included, runs as one compiled call
(``cea_arm_model.fast.rk4_period``, the same arithmetic as ``rk4_step`` and the same
hard stops, ``hard_stops.apply_hard_stops``, so the states are bit-identical). Simulated
time is kept as an integer count of periods, so stamps are exact integer nanoseconds and
two runs with the same commands give bit-identical states.

``check_command`` turns a received (names, efforts) pair into a torque vector (6,) [N m]
in the model's joint order, or raises ``CommandError`` saying what is wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import backend
from .checks import joint_vector
from .hard_stops import LOWER, apply_hard_stops
from .integrate import rk4_step
from .joints import N_JOINTS, JointOrderError, reorder
from .params import ArmParams

MODES = ("lockstep", "realtime")


class CommandError(ValueError):
    """A received effort command is malformed; the message (starting with ``kind``) says what is wrong.

    ``kind`` names the class of fault (e.g. ``"unknown joint names"``), for per-kind log throttling.
    """

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def check_command(names, efforts, joint_names) -> np.ndarray:
    """Efforts (6,) [N m] in ``joint_names`` order from a command's ``names`` and ``efforts``.

    Names in another order are reordered by name (``cea_arm_model.joints.reorder``).
    Raises ``CommandError`` of kind ``wrong lengths``, ``unknown joint names``,
    ``repeated joint names``, ``missing joints`` (see ``JOINT_ORDER_FAULTS``) or
    ``non-finite effort``.
    """
    if names == joint_names and len(efforts) == N_JOINTS:
        # The usual case (a controller answering in the arm's order): one finiteness test.
        tau = np.array(efforts, dtype=float)
        if np.isfinite(tau).all():
            return tau
    try:
        tau = reorder(names, np.asarray(efforts, dtype=float).reshape(-1), joint_names, what="efforts")
    except JointOrderError as err:
        raise CommandError(err.kind, str(err)) from err
    bad = [joint_names[j] for j in np.nonzero(~np.isfinite(tau))[0]]
    if bad:
        raise CommandError("non-finite effort", f"non-finite effort: NaN or infinite value for {bad}")
    return tau


def steps_per_period(physics_step: float, publish_rate: float) -> int:
    """Physics steps in one publish period; ``ValueError`` unless it is a whole number >= 1."""
    if not (math.isfinite(physics_step) and physics_step > 0):
        raise ValueError(f"physics_step: must be a positive number of seconds, got {physics_step}")
    if not (math.isfinite(publish_rate) and publish_rate > 0):
        raise ValueError(f"publish_rate: must be a positive rate in Hz, got {publish_rate}")
    period = 1.0 / publish_rate
    n = round(period / physics_step)
    if n < 1 or abs(n * physics_step - period) > 1e-9 * period:
        raise ValueError(
            f"publish_rate: the publish period 1/{publish_rate} = {period} s must be a whole multiple "
            f"of physics_step = {physics_step} s")
    if abs(period * 1e9 - round(period * 1e9)) > 1e-6:
        raise ValueError(f"publish_rate: the publish period {period} s is not a whole number of nanoseconds")
    return n


@dataclass
class StepReport:
    """What happened during one ``advance``.

    ``contacts``: new hard-stop contacts as (joint index, "lower" | "upper", time into the
    period [s]).
    """

    contacts: list = field(default_factory=list)


class ArmSimulation:
    """One simulated arm advanced period by period.

    ``params``: the model; ``physics_step`` [s]; ``publish_rate`` [Hz];
    ``torque_limit`` (6,) [N m] (default ``params.torque_limit``, tau_max r_red);
    ``q_init``, ``qdot_init`` (6,) the initial (and reset) state; ``hard_stops``: stop the
    joints at ``params.q_min``/``q_max`` (the default, as the simulator node does); False
    for an arm without stops (the report's model), whose start may lie outside the limits.
    """

    def __init__(self, params: ArmParams, physics_step: float, publish_rate: float,
                 q_init, qdot_init=None, torque_limit=None, hard_stops: bool = True):
        self.params = params
        self.hard_stops = bool(hard_stops)
        # Where the stops act: the joint limits, or nowhere (no finite angle is beyond +-inf).
        self._stop_min = params.q_min if self.hard_stops else np.full(N_JOINTS, -np.inf)
        self._stop_max = params.q_max if self.hard_stops else np.full(N_JOINTS, np.inf)
        self.physics_step = float(physics_step)
        self.substeps = steps_per_period(self.physics_step, float(publish_rate))
        self.period_ns = int(round(1e9 / float(publish_rate)))
        self._fast = backend.kernels()          # the model's numba kernels, or None (numpy path)
        self._packed = self._fast.pack(params) if self._fast is not None else None
        self._q_buf, self._qdot_buf = np.empty(N_JOINTS), np.empty(N_JOINTS)
        self._contacts = np.empty((N_JOINTS * self.substeps, 3), dtype=np.int64)  # (joint, side, step)
        self.set_torque_limit(params.torque_limit if torque_limit is None else torque_limit)
        self.set_initial_state(q_init, np.zeros(N_JOINTS) if qdot_init is None else qdot_init)
        self.period_index = 0
        self.saturated_commands = 0            # commands with at least one joint over its limit
        self.saturations = np.zeros(N_JOINTS, dtype=np.int64)  # per joint
        self.reset()

    # ---- configuration -------------------------------------------------------------
    def set_torque_limit(self, torque_limit) -> None:
        lim = joint_vector(torque_limit, "torque_limits")
        if np.any(lim <= 0):
            raise ValueError(f"torque_limits: every limit must be > 0 N m, got {lim.tolist()}")
        self.torque_limit = lim

    def set_initial_state(self, q_init, qdot_init) -> None:
        q0 = joint_vector(q_init, "initial_positions")
        v0 = joint_vector(qdot_init, "initial_velocities")
        outside = np.nonzero((q0 < self._stop_min) | (q0 > self._stop_max))[0]
        if outside.size:
            raise ValueError(
                f"initial_positions: joints {[int(j) + 1 for j in outside]} are outside the joint limits "
                f"[{self.params.q_min.round(4).tolist()}, {self.params.q_max.round(4).tolist()}]")
        self.q_init, self.qdot_init = q0, v0

    # ---- state ---------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial state (time keeps running: stamps never go back)."""
        self.q = self.q_init.copy()
        self.qdot = self.qdot_init.copy()
        self.applied = np.zeros(N_JOINTS)      # torque applied over the last period [N m]
        self.in_contact = np.zeros(N_JOINTS, dtype=bool)

    @property
    def time_ns(self) -> int:
        """Simulated time of the current state [ns]."""
        return self.period_index * self.period_ns

    def warm_up(self) -> None:
        """One throw-away physics step, so the integrator's first-call cost (compiling or
        loading its kernel) is paid now rather than inside the first period."""
        rk4_step(self.params, self.q.copy(), self.qdot.copy(), np.zeros(N_JOINTS), self.physics_step)
        if self._fast is not None:
            self._fast.rk4_period(self._packed, self.q.copy(), self.qdot.copy(), np.zeros(N_JOINTS),
                                  self.physics_step, 1, self._stop_min, self._stop_max,
                                  self.in_contact.copy(), self._q_buf, self._qdot_buf, self._contacts)

    def reset_step(self) -> None:
        """Spend this period returning to the initial state (used for ``~/reset``)."""
        self.period_index += 1
        self.reset()

    def saturate(self, tau) -> np.ndarray:
        """``tau`` clipped to +-torque_limit, counting the saturated joints."""
        over = np.abs(tau) > self.torque_limit
        if over.any():
            self.saturated_commands += 1
            self.saturations += over
            return np.clip(tau, -self.torque_limit, self.torque_limit)
        return tau

    def advance(self, tau, braked: bool = False) -> StepReport:
        """One publish period with torque ``tau`` (6,) [N m], saturated here, held throughout.

        ``braked``: the brakes hold every joint (position kept, velocity 0, no torque applied).
        """
        report = StepReport()
        self.period_index += 1
        if braked:
            self.qdot = np.zeros(N_JOINTS)
            self.applied = np.zeros(N_JOINTS)
            return report
        tau = np.ascontiguousarray(self.saturate(np.asarray(tau, dtype=float)))
        self.applied = tau
        q, qdot = self.q, self.qdot
        q_min, q_max = self._stop_min, self._stop_max
        in_contact = self.in_contact.copy()
        found = -1
        if self._fast is not None:
            # The whole period, hard stops included, in one compiled call.
            found = self._fast.rk4_period(self._packed, q, qdot, tau, self.physics_step, self.substeps,
                                          q_min, q_max, in_contact, self._q_buf, self._qdot_buf, self._contacts)
            if found >= 0:
                q, qdot = self._q_buf.copy(), self._qdot_buf.copy()
            else:
                # a failed step: the step-by-step loop below raises the ValueError that names it
                in_contact = self.in_contact.copy()
        if found < 0:
            found = 0
            for k in range(1, self.substeps + 1):
                q, qdot = rk4_step(self.params, q, qdot, tau, self.physics_step)
                found = apply_hard_stops(q, qdot, q_min, q_max, in_contact, self._contacts, found, k)
        for j, side, k in self._contacts[:found]:
            report.contacts.append((int(j), "lower" if side == LOWER else "upper", int(k) * self.physics_step))
        self.q, self.qdot, self.in_contact = q, qdot, in_contact
        return report
