"""Closed-loop tracking runs of a sampled control law on the simulator's core.

``simulate_tracking`` runs a law (PD + gravity or computed torque, ``control_law``'s reference
forms through ``control_design.law_torque``) against a reference q_d(t) on
``cea_arm_model.simulation.ArmSimulation``, the same integrator, saturation and hard stops as
the simulator node: the torque computed from the state at t_k = k T is held over
[t_k, t_k + T] while the arm advances one physics step at a time, so every physics step's
state is in the run. No extra delay: the command computed at t_k acts from t_k, as the
simulator applies a command stamped t_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cea_arm_model.checks import joint_vector
from cea_arm_model.constants import TRACKING_TOLERANCE
from cea_arm_model.control_design import check_period, gain_vector, law_torque
from cea_arm_model.control_law import check_law
from cea_arm_model.joints import N_JOINTS
from cea_arm_model.params import ArmParams
from cea_arm_model.simulation import ArmSimulation, steps_per_period

#: A joint speed [rad/s] beyond which a tracking run is declared diverged and stopped.
DIVERGED_SPEED = 1e6
#: The simulator's torque limit of a run without saturation: no finite torque exceeds it.
NO_LIMIT = np.finfo(float).max


@dataclass(frozen=True, eq=False)
class TrackingRun:
    """A simulated sampled tracking run (PD + gravity or computed torque), sampled at every physics step.

    t (K,) [s]; q, qdot, q_d, qdot_d (K, 6); error = q_d - q (K, 6) [rad];
    tau (K, 6) [N m]: torque applied from t_k (held between control updates);
    saturated (K, 6) bool: tau was clipped at the limit; updates_saturated (6,): number of
    control updates clipped per joint; n_updates: control updates made; control_period,
    physics_step [s]; torque_limit (6,); diverged: the state became non-finite or a joint
    speed exceeded DIVERGED_SPEED, and the run stopped (arrays end at the last good sample);
    law: the control law ("pd_gravity" or "computed_torque"); contacts: hard-stop contacts
    (joint index, time [s]) when the run applied the simulator's hard stops.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    q_d: np.ndarray
    qdot_d: np.ndarray
    error: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    updates_saturated: np.ndarray
    n_updates: int
    kp: np.ndarray
    kd: np.ndarray
    control_period: float
    physics_step: float
    torque_limit: np.ndarray
    diverged: bool = False
    law: str = "pd_gravity"
    contacts: tuple = ()

    @property
    def max_abs_error(self) -> np.ndarray:
        """max_t |q_d - q| per joint (6,) [rad]."""
        return np.abs(self.error).max(axis=0)

    @property
    def peak_torque(self) -> np.ndarray:
        """max_t |tau| per joint (6,) [N m]."""
        return np.abs(self.tau).max(axis=0)

    @property
    def worst_joint(self) -> int:
        """Index (0-based) of the joint with the largest error."""
        return int(np.argmax(self.max_abs_error))

    def within_error(self, bound: float) -> bool:
        """Every joint's error stayed <= ``bound`` [rad] and the run did not diverge."""
        return (not self.diverged) and bool(np.all(self.max_abs_error <= bound))

    def within_torque_limits(self) -> bool:
        """No control update was clipped (the law never asked for more than the limit)."""
        return bool(np.all(self.updates_saturated == 0)) and bool(np.all(self.peak_torque <= self.torque_limit))

    def ok(self, error_bound: float = TRACKING_TOLERANCE) -> bool:
        """Both: errors within ``error_bound`` [rad] and torques within the limits."""
        return self.within_error(error_bound) and self.within_torque_limits()

    def summary(self) -> str:
        e = ", ".join(f"{v:.4f}" for v in self.max_abs_error)
        p = ", ".join(f"{v:.0f}" for v in self.peak_torque)
        s = ", ".join(str(int(v)) for v in self.updates_saturated)
        return (f"T = {self.control_period * 1e3:g} ms: max |error| [rad] ({e}); peak |tau| [N m] ({p});"
                f" saturated updates ({s}){'; DIVERGED' if self.diverged else ''}")



def _reference_samples(q_ref, t: np.ndarray):
    """q_d, qdot_d, qddot_d (K, 6) from q_ref, vectorised when it accepts an array of times."""
    try:
        out = q_ref(t)
        q_d, qd_d, qdd_d = (np.asarray(out[k], dtype=float) for k in range(3))
        if all(a.shape == (t.size, N_JOINTS) for a in (q_d, qd_d, qdd_d)):
            return q_d, qd_d, qdd_d
    except (TypeError, ValueError, IndexError):
        pass
    q_d = np.empty((t.size, N_JOINTS))
    qd_d = np.empty((t.size, N_JOINTS))
    qdd_d = np.empty((t.size, N_JOINTS))
    for k, tk in enumerate(t):
        out = q_ref(float(tk))
        q_d[k], qd_d[k], qdd_d[k] = out[0], out[1], out[2]
    return q_d, qd_d, qdd_d



def simulate_tracking(
    params: ArmParams,
    q_ref,
    kp,
    kd,
    *,
    t_final: float,
    control_period: float,
    physics_step: float = 1e-4,
    t_end: float | None = None,
    q0=None,
    qdot0=None,
    saturate: bool = True,
    law: str = "pd_gravity",
    plant: ArmParams | None = None,
    hard_stops: bool = False,
) -> TrackingRun:
    """Simulate a sampled control law tracking ``q_ref`` on ``ArmSimulation``.

    q_ref: callable t [s] -> (q_d, qdot_d, qddot_d) (each (6,); if it also accepts an
      array (M,) and returns (M, 6) arrays, e.g. ``functools.partial(quintic, q0, q1, tf)``,
      it is evaluated once, vectorised).
    kp (6,) [N m/rad], kd (6,) [N m s/rad].
    t_final: the reference's duration [s]; t_end: where the run stops [s], default
      ``t_final`` (the report's figures end with the motion); use a later t_end to watch
      the settling.
    control_period T [s]: Gamma is computed from the state at t_k = k T and held over
      [t_k, t_k + T]; it must be a whole multiple of physics_step [s] (the RK4 step).
    q0, qdot0 (6,): initial state, default q_ref(0) and zero.
    saturate: clip Gamma to +-params.torque_limit (as the drives do) and count it.
    law: "pd_gravity" (kp [N m/rad], kd [N m s/rad]) or "computed_torque" (kp [1/s^2],
      kd [1/s], qddot_d fed forward), evaluated with the controller's model ``params``.
    plant: the simulated arm's model (default ``params``), e.g. ``payload.with_payload``'s
      arm carrying a payload the controller does not know.
    hard_stops: the simulator's hard stops at the plant's joint limits (contacts recorded in
      the run); off by default, as in the report's model, which has none.
    """
    check_law(law)
    plant = params if plant is None else plant
    t_ctrl = check_period(control_period)
    h = check_period(physics_step)
    try:
        n_sub = steps_per_period(h, 1.0 / t_ctrl)
    except ValueError as err:
        raise ValueError(f"control_period: {t_ctrl} s is not a whole multiple of physics_step {h} s") from err
    t_final = check_period(t_final)
    t_end = t_final if t_end is None else check_period(t_end)
    kp = gain_vector(kp, "kp", positive=False)
    kd = gain_vector(kd, "kd", positive=False)
    if not callable(q_ref):
        raise ValueError(f"q_ref: expected a callable t -> (q_d, qdot_d, qddot_d), got {type(q_ref).__name__}")

    n_steps = int(round(t_end / h))
    t = np.arange(n_steps + 1) * h
    q_d, qd_d, qdd_d = _reference_samples(q_ref, t)
    q = joint_vector(q_d[0] if q0 is None else q0, "q0")
    qd = np.zeros(N_JOINTS) if qdot0 is None else joint_vector(qdot0, "qdot0")
    limit = np.array(params.torque_limit)
    law_limit = limit if saturate else np.full(N_JOINTS, np.inf)
    # One physics step per simulator period, so every step's state is recorded; the law's
    # torque, already clipped to its limit, is held over n_sub of them.
    arm = ArmSimulation(plant, h, 1.0 / h, q, qd, torque_limit=limit if saturate else np.full(N_JOINTS, NO_LIMIT),
                        hard_stops=hard_stops)

    qs = np.empty((n_steps + 1, N_JOINTS))
    qds = np.empty((n_steps + 1, N_JOINTS))
    taus = np.empty((n_steps + 1, N_JOINTS))
    sats = np.zeros((n_steps + 1, N_JOINTS), dtype=bool)
    updates_saturated = np.zeros(N_JOINTS, dtype=int)
    n_updates = 0
    tau = np.zeros(N_JOINTS)
    sat = np.zeros(N_JOINTS, dtype=bool)
    last = n_steps
    diverged = False
    found = []
    for k in range(n_steps + 1):
        q, qd = arm.q, arm.qdot
        if k % n_sub == 0:
            tau, sat = law_torque(params, law, q, qd, q_d[k], qd_d[k], qdd_d[k], kp, kd, law_limit)
            n_updates += 1
            updates_saturated += sat
        qs[k] = q
        qds[k] = qd
        taus[k] = tau
        sats[k] = sat
        if k == n_steps:
            break
        try:
            report = arm.advance(tau)
        except ValueError:  # an RK4 stage overflowed (inputs were checked above)
            last, diverged = k, True
            break
        if not (np.all(np.isfinite(arm.q)) and np.all(np.abs(arm.qdot) < DIVERGED_SPEED)):
            last, diverged = k, True
            break
        found += [(j, float(k + 1) * h) for j, _side, _into in report.contacts]
    sl = slice(0, last + 1)
    return TrackingRun(
        t=t[sl], q=qs[sl], qdot=qds[sl], q_d=q_d[sl], qdot_d=qd_d[sl], error=q_d[sl] - qs[sl], tau=taus[sl],
        saturated=sats[sl], updates_saturated=updates_saturated, n_updates=n_updates, kp=kp, kd=kd,
        control_period=t_ctrl, physics_step=h, torque_limit=limit, diverged=diverged, law=law,
        contacts=tuple(found),
    )
