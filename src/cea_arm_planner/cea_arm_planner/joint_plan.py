"""Quintic joint moves: the report's minimum time, stretched until inverse dynamics fits
and (for minimum-time moves under the PD + gravity law) until the controller can track it.

A rest-to-rest quintic ``q(t) = q0 + r(t/T) D`` keeps its path when its duration T
changes; only the speed along it scales. With u = 1/T the torque it needs is, at every
point s = t/T of the path (``inverse_dynamics`` is linear in qddot and quadratic in qdot):

    tau(s; T) = a(s) u^2 + f(s) u + g(s),
    a = A(q) r''(s) D + C(q, r'(s) D),   f = Fv r'(s) D,   g = G(q(s)).

So one inverse-dynamics pass at T = 1 gives the torque for every T, and the shortest T
that keeps every |tau_j| <= fraction * limit_j on the checked samples is the inverse of
the smallest positive root of ``a u^2 + f u + g = +-limit``: exact, no search.

The controller feeds forward gravity only: the dynamic part ``a u^2 + f u`` comes from its
feedback, ``Kp e`` to first order. Keeping ``|a u^2 + f u| <= Kp tol`` per joint bounds
the tracking error near ``tol`` [rad]; the same roots give the shortest such T.

Under computed torque (``law="computed_torque"``) the controller feeds the whole
``a u^2 + f u + g`` forward through its model, so its feedback does not have to produce the
dynamic torque and that tracking bound does not apply: the torque bound replaces it, the
feedforward (inverse dynamics with friction) within ``torque_fraction`` of each limit, which
leaves ``(1 - torque_fraction)`` of the limit to the feedback that corrects the model's errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cea_arm_model import ArmParams, TorqueCheck, inverse_dynamics, minimum_time, quintic
from cea_arm_model.checks import joint_vector
from cea_arm_model.control_law import check_law

#: Points of the path s in [0, 1] where the torque is checked (1 % of the duration apart).
TORQUE_CHECK_SAMPLES = 101


@dataclass(frozen=True)
class TorqueProfile:
    """The torque of the quintic path as ``a u^2 + f u + g`` [N m], each (M, 6), u = 1/T [1/s]."""

    inertial: np.ndarray
    friction: np.ndarray
    gravity: np.ndarray

    def at(self, duration: float) -> np.ndarray:
        """Torques (M, 6) [N m] at the checked samples for a move lasting ``duration`` [s]."""
        u = 1.0 / duration
        return self.inertial * u**2 + self.friction * u + self.gravity

    def check(self, params: ArmParams, duration: float) -> TorqueCheck:
        """Peak |tau| (6,) against the joint torque limits (same as cea_arm_model.check_torques)."""
        peak = np.max(np.abs(self.at(duration)), axis=0)
        limit = np.array(params.torque_limit)
        return TorqueCheck(peak=peak, limit=limit, ok=bool(np.all(peak <= limit)))


def torque_profile(params: ArmParams, q_start: np.ndarray, q_goal: np.ndarray, samples: int = TORQUE_CHECK_SAMPLES) -> TorqueProfile:
    """Decompose the quintic's torque over ``samples`` points of its path (see module doc)."""
    s = np.linspace(0.0, 1.0, samples)
    q, qd_unit, qdd_unit = quintic(q_start, q_goal, 1.0, s)
    # One batched pass: rows [0, M) give a + g, rows [M, 2M) (at rest) give g.
    n = q.shape[0]
    zeros = np.zeros_like(q)
    both = inverse_dynamics(params, np.vstack([q, q]), np.vstack([qd_unit, zeros]), np.vstack([qdd_unit, zeros]))
    gravity = both[n:]
    return TorqueProfile(inertial=both[:n] - gravity, friction=params.viscous_friction * qd_unit, gravity=gravity)


def _smallest_positive_root(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Smallest u > 0 with a u^2 + b u + c = 0 over all elements; inf if there is none."""
    with np.errstate(divide="ignore", invalid="ignore"):
        quadratic = np.abs(a) > 1e-12 * (np.abs(b) + np.abs(c) + 1e-300)
        disc = b * b - 4.0 * a * c
        root = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
        r1 = np.where(quadratic, (-b - root) / (2.0 * a), -c / b)
        r2 = np.where(quadratic, (-b + root) / (2.0 * a), np.nan)
    roots = np.concatenate([r1.ravel(), r2.ravel()])
    roots = roots[np.isfinite(roots) & (roots > 0.0)]
    return float(roots.min()) if roots.size else math.inf


def torque_minimum_time(params: ArmParams, profile: TorqueProfile, torque_fraction: float) -> float:
    """Shortest duration [s] whose torques stay within ``torque_fraction`` of the limits.

    Raises ValueError when gravity alone already exceeds that (no duration helps).
    """
    limit = torque_fraction * np.array(params.torque_limit)
    held = np.max(np.abs(profile.gravity), axis=0)
    if np.any(held > limit):
        j = int(np.argmax(held / limit))
        raise ValueError(
            f"holding the path against gravity needs {held[j]:.1f} N m on {params.joint_names[j]}, "
            f"more than {torque_fraction:g} x its {params.torque_limit[j]:.0f} N m limit"
        )
    u_max = min(
        _smallest_positive_root(profile.inertial, profile.friction, profile.gravity - limit),
        _smallest_positive_root(profile.inertial, profile.friction, profile.gravity + limit),
    )
    return 0.0 if math.isinf(u_max) else 1.0 / u_max


def tracking_minimum_time(profile: TorqueProfile, kp, tracking_tolerance: float) -> float:
    """Shortest duration [s] whose dynamic torque ``|a u^2 + f u|`` (M, 6) stays within
    ``kp * tracking_tolerance`` on every joint: what the PD + gravity law (no feedforward)
    produces from a tracking error of ``tracking_tolerance`` [rad]. kp (6,) [N m/rad] > 0.
    0 (no constraint) when ``tracking_tolerance`` is 0.
    """
    kp = joint_vector(kp, "kp")
    if np.any(kp <= 0.0):
        raise ValueError(f"kp: every gain must be > 0 N m/rad, got {kp.tolist()}")
    if not (math.isfinite(tracking_tolerance) and tracking_tolerance >= 0.0):
        raise ValueError(f"tracking_tolerance: must be >= 0 rad, got {tracking_tolerance!r}")
    if tracking_tolerance == 0.0:
        return 0.0
    limit = np.broadcast_to(kp * tracking_tolerance, profile.inertial.shape)
    u_max = min(_smallest_positive_root(profile.inertial, profile.friction, -limit),
                _smallest_positive_root(profile.inertial, profile.friction, limit))
    return 0.0 if math.isinf(u_max) else 1.0 / u_max


@dataclass(frozen=True)
class JointPlan:
    """A quintic move sampled for publishing.

    t (M,) [s] from the start; q, qdot, qddot (M, 6) [rad, rad/s, rad/s^2];
    ``duration`` [s] the move's length; ``requested`` [s] what was asked (0 = minimum
    time); ``report_bound`` [s] the report's k_a bound; ``torque_bound`` [s] the shortest
    duration the torque limits allow; ``tracking_bound`` [s] the shortest duration the
    controller tracks within the tracking tolerance (0 = not checked; applied to
    minimum-time moves only); ``bound`` which of "requested", "report", "torque",
    "tracking" (or "hold" for a zero move) set ``duration``; ``stretched`` if the torque
    limits (or, at minimum time, the tracking bound) made the move longer than asked (or
    than the report's bound); ``torque`` the peak torques at ``duration``; ``note`` a
    sentence for the status message and the log.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    duration: float
    requested: float
    report_bound: float
    torque_bound: float
    tracking_bound: float
    bound: str
    stretched: bool
    torque: TorqueCheck
    note: str


def sample_times(duration: float, sample_period: float) -> np.ndarray:
    """Uniform times 0..duration [s], (n + 1,), n = ceil(duration / sample_period) steps."""
    steps = max(1, math.ceil(duration / sample_period - 1e-9))
    return np.linspace(0.0, duration, steps + 1)


def plan_joint_move(
    params: ArmParams,
    q_start: np.ndarray,
    q_goal: np.ndarray,
    *,
    duration: float,
    mu2: float,
    sample_period: float,
    torque_fraction: float = 0.9,
    tracking_kp=None,
    tracking_tolerance: float = 0.0,
    law: str = "pd_gravity",
) -> JointPlan:
    """Plan a rest-to-rest quintic from q_start to q_goal (6,) [rad].

    ``duration`` [s]: 0 asks for the minimum time: the longest of the report's bound
    ``minimum_time(params, q_start, q_goal, mu2)``, the torque bound (every torque within
    ``torque_fraction`` of its limit) and the tracking bound (``tracking_minimum_time``
    with the controller's ``tracking_kp`` (6,) [N m/rad] and ``tracking_tolerance``
    [rad]; off when ``tracking_kp`` is None or the tolerance 0). A positive duration is
    kept when the torques allow it and stretched to the torque bound otherwise
    (``stretched`` says so); the tracking bound does not apply to it. Samples every
    ``sample_period`` [s] or closer. Raises ValueError if no duration can respect the
    torque limits. ``law``: the controller's law; under "computed_torque" the tracking bound is
    not applied (0: the controller feeds the dynamics forward; the torque bound replaces it).
    """
    check_law(law)
    if law == "computed_torque":
        tracking_kp = None
    if not (math.isfinite(duration) and duration >= 0.0):
        raise ValueError(f"duration: must be >= 0 s, got {duration!r}")
    if not (math.isfinite(sample_period) and sample_period > 0.0):
        raise ValueError(f"sample_period: must be > 0 s, got {sample_period!r}")
    if not (0.0 < torque_fraction <= 1.0):
        raise ValueError(f"torque_fraction: must be in (0, 1], got {torque_fraction!r}")
    if np.max(np.abs(q_goal - q_start)) < 1e-12:
        # Nothing to move: hold the goal (for one sample period at minimum time).
        report_bound = torque_bound = tracking_bound = 0.0
        profile = torque_profile(params, q_start, q_goal, samples=2)
        candidates = {"requested" if duration > 0.0 else "hold": duration or sample_period}
    else:
        report_bound = minimum_time(params, q_start, q_goal, mu2)
        profile = torque_profile(params, q_start, q_goal)
        torque_bound = torque_minimum_time(params, profile, torque_fraction)
        tracking_bound = (0.0 if tracking_kp is None
                          else tracking_minimum_time(profile, tracking_kp, tracking_tolerance))
        if duration > 0.0:
            candidates = {"requested": duration, "torque": torque_bound}
        else:
            candidates = {"report": report_bound, "torque": torque_bound, "tracking": tracking_bound,
                          "sample period": sample_period}
    # The first of the longest wins a tie, so "requested"/"report" stand unless exceeded.
    bound = max(candidates, key=lambda name: candidates[name])
    total = candidates[bound]
    base_name = "requested" if duration > 0.0 else "report"
    stretched = bound in ("torque", "tracking") and total > candidates.get(base_name, 0.0)
    asked = f"the requested {duration:.4f} s" if duration > 0.0 else f"the report's bound {report_bound:.4f} s"
    tracks = (f"tracking within {tracking_tolerance:g} rad needs {tracking_bound:.4f} s"
              if tracking_bound > 0.0 else
              "computed torque feeds the dynamics forward: no PD tracking bound" if law == "computed_torque" else "")
    if bound == "torque" and stretched:
        note = (f"stretched from {asked} to {total:.4f} s to keep torques within "
                f"{torque_fraction:g} x the limits" + (f" ({tracks})" if tracks else ""))
    elif bound == "tracking" and stretched:
        note = (f"stretched from {asked} to {total:.4f} s so the controller's feedback, Kp x error, can produce "
                f"the dynamic torque with a tracking error within {tracking_tolerance:g} rad "
                f"(torque limits allow {torque_bound:.4f} s)")
    else:
        note = f"duration {total:.4f} s ({asked}; torque limits allow {torque_bound:.4f} s"
        if tracks and duration > 0.0 and tracking_bound > 0.0:
            note += f"; at minimum time {tracks}"
        elif tracks:
            note += f"; {tracks}"
        note += ")"
    t = sample_times(total, sample_period)
    q, qd, qdd = quintic(q_start, q_goal, total, t)
    # q0 + 1.0 * (q_goal - q0) can round past q_goal: end exactly on the goal, and keep
    # every sample inside the limits (a goal on a limit must not come out 1 ulp beyond it).
    q[-1] = q_goal
    q = np.clip(q, params.q_min, params.q_max)
    return JointPlan(t=t, q=q, qdot=qd, qddot=qdd, duration=total, requested=duration,
                     report_bound=report_bound, torque_bound=torque_bound, tracking_bound=tracking_bound,
                     bound=bound, stretched=stretched, torque=profile.check(params, total), note=note)
