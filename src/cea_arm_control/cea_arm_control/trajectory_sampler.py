"""Joint trajectories with ros2_control joint_trajectory_controller semantics, without ROS.

``validate_trajectory`` turns the fields of a ``trajectory_msgs/JointTrajectory`` (names,
per-point lists, times) into a checked ``ValidatedTrajectory`` in the arm's joint order, or
raises ``TrajectoryError`` (a ``ValueError``) saying what is wrong; ``validate_arrays`` does
the same from per-field (M, k) arrays (``cea_arm_ros.trajectory_cdr`` reads them from the
serialized message). A ``ValidatedTrajectory`` keeps its points' values stored point
after point, and a ``TrajectorySampler`` builds a segment's coefficients from its two
points when time reaches it (``cea_arm_model.polynomial.SegmentForm``): nothing is built
per segment when a trajectory arrives, however long it is. The sampler samples it in
time: the segment between two points is

* quintic when both points give positions, velocities and accelerations,
* cubic (Hermite) when both give positions and velocities,
* linear otherwise (positions only);

before the first point it interpolates from the desired state at activation (when the
first point's ``time_from_start`` is > 0, as JTC does), and after the last point it
holds the last position with zero velocity and acceleration.

A trajectory that takes over after its start time (a non-zero stamp already passed) is
sampled where it is by then, as JTC's sampler does; ``check_late_start`` refuses one whose
set-point would thereby jump further than a tolerance from the current one (JTC's path
tolerance on its first sample): the part of the motion it skips.

Times in seconds [s] (floats), positions [rad], velocities [rad/s], accelerations
[rad/s^2], arrays (6,) in the arm's joint order, (M, 6) per point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cea_arm_model.joints import JointOrderError, joint_order
from cea_arm_model.polynomial import (
    CUBIC_FORM,
    LINEAR_FORM,
    QUINTIC_FORM,
    cubic_coefficients,
    evaluate_polynomial,
    hold_coefficients,
    linear_coefficients,
    point_coefficients,
    quintic_coefficients,
)


class TrajectoryError(ValueError):
    """A trajectory that cannot be followed; the message says which field and why."""


class JointNamesError(TrajectoryError):
    """Unknown, missing or repeated joint names (FollowJointTrajectory's INVALID_JOINTS)."""


class StaleTrajectory(TrajectoryError):
    """A trajectory whose time is past: ended before it arrived, or started too long before it
    took over (FollowJointTrajectory's OLD_HEADER_TIMESTAMP)."""


@dataclass(frozen=True)
class ValidatedTrajectory:
    """A validated trajectory in the arm's joint order.

    times: (M,) time_from_start [s], strictly increasing, >= 0.
    positions: (M, 6) [rad]; velocities, accelerations: (M, 6) or None when not given.
    point_values: (M, F, 6) the F fields given (positions, velocities, accelerations in
    that order), point after point (``stack_fields``), built here when not given.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None
    accelerations: np.ndarray | None
    point_values: np.ndarray | None = None

    def __post_init__(self):
        if self.point_values is None:
            values = stack_fields(self)
            values.setflags(write=False)
            object.__setattr__(self, "point_values", values)

    @property
    def duration(self) -> float:
        """time_from_start of the last point [s]."""
        return float(self.times[-1])

    @property
    def interpolation(self) -> str:
        """'quintic', 'cubic' or 'linear' (what the fields given allow)."""
        if self.velocities is None:
            return "linear"
        return "cubic" if self.accelerations is None else "quintic"

    @property
    def form(self):
        """The ``SegmentForm`` of its segments (boundary values: ``point_values`` of two points)."""
        return {"linear": LINEAR_FORM, "cubic": CUBIC_FORM, "quintic": QUINTIC_FORM}[self.interpolation]


@dataclass(frozen=True)
class DesiredState:
    """Desired joint state at one instant: q [rad], qdot [rad/s], qddot [rad/s^2], each (6,)."""

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray

    @staticmethod
    def hold(q) -> "DesiredState":
        """Standing still at ``q``."""
        q = np.array(q, dtype=float)
        return DesiredState(q, np.zeros_like(q), np.zeros_like(q))


def _point_field(points, field_name: str, k_joints: int, required: bool):
    """Stack one per-point field into (M, k) or None; all points must agree on giving it.
    Refusals as ``_check_field``."""
    rows = [np.asarray(getattr(p, field_name) if not isinstance(p, dict) else p.get(field_name, ()), dtype=float)
            for p in points]
    given = [r.size > 0 for r in rows]
    if not any(given):
        if required:
            raise TrajectoryError(f"points have no {field_name}")
        return None
    if not all(given):
        missing = [i for i, g in enumerate(given) if not g]
        raise TrajectoryError(f"inconsistent lengths: {field_name} given on some points but empty on points {missing}")
    for i, r in enumerate(rows):
        if r.shape != (k_joints,):
            raise TrajectoryError(
                f"inconsistent lengths: point {i} has {r.size} {field_name} for {k_joints} joint names")
    return _check_field(np.stack(rows), field_name, k_joints, required)


def _check_field(arr, field_name: str, k_joints: int, required: bool):
    """A per-point field given as an (M, k) array (None: no point gives it): k must be the
    number of joint names, every value finite."""
    if arr is None:
        if required:
            raise TrajectoryError(f"points have no {field_name}")
        return None
    arr = np.asarray(arr, dtype=float)
    if arr.shape[1] != k_joints:
        raise TrajectoryError(
            f"inconsistent lengths: point 0 has {arr.shape[1]} {field_name} for {k_joints} joint names")
    finite = np.isfinite(arr)
    if not finite.all():
        i, j = (int(v) for v in np.argwhere(~finite)[0])
        raise TrajectoryError(f"{field_name} of point {i} holds NaN or infinite values (joint index {j})")
    return arr


def _joint_order(joint_names, arm_joint_names):
    names = [str(n) for n in joint_names]
    try:
        return names, joint_order(names, list(arm_joint_names))
    except JointOrderError as err:
        raise JointNamesError(str(err)) from err


def _check_times(times, n_points: int) -> np.ndarray:
    t = np.asarray(times, dtype=float)
    if t.shape != (n_points,):
        raise TrajectoryError(f"inconsistent lengths: {t.size} times for {n_points} points")
    if not np.all(np.isfinite(t)):
        raise TrajectoryError("time_from_start holds NaN or infinite values")
    if t[0] < 0:
        raise TrajectoryError(f"time_from_start of point 0 is negative ({t[0]:g} s)")
    steps = np.diff(t)
    bad = steps <= 0
    if np.any(bad):
        i = int(np.argmax(bad))
        raise TrajectoryError(
            f"time_from_start not strictly increasing: point {i + 1} at {t[i + 1]:g} s after point {i} at {t[i]:g} s")
    return t


def validate_trajectory(joint_names, points, times, arm_joint_names, q_min, q_max) -> ValidatedTrajectory:
    """Check and reorder a trajectory.

    joint_names: names in the message's order; points: objects (or dicts) with
    ``positions``, ``velocities``, ``accelerations`` sequences in that order; times:
    time_from_start of each point [s]; arm_joint_names: the arm's order (6 names);
    q_min, q_max: (6,) joint limits [rad].

    Refuses (TrajectoryError): unknown, missing or repeated joint names; no points;
    per-point lengths that do not match the names (or a field given on some points
    only); accelerations without velocities; NaN or infinite values; negative or
    non-increasing times; positions outside [q_min, q_max].
    """
    names, order = _joint_order(joint_names, arm_joint_names)
    points = list(points)
    if not points:
        raise TrajectoryError("no points")
    t = _check_times(times, len(points))
    k = len(names)
    pos = _point_field(points, "positions", k, required=True)
    vel = _point_field(points, "velocities", k, required=False)
    acc = _point_field(points, "accelerations", k, required=False)
    return _finish(arm_joint_names, order, t, pos, vel, acc, q_min, q_max)


def validate_arrays(joint_names, times, positions, velocities, accelerations, arm_joint_names, q_min,
                    q_max) -> ValidatedTrajectory:
    """``validate_trajectory`` for fields given as arrays: times (M,) [s]; positions (M, k)
    [rad]; velocities, accelerations (M, k) or None when no point gives them; k values per
    point in ``joint_names`` order. The same checks and refusals."""
    names, order = _joint_order(joint_names, arm_joint_names)
    t = np.asarray(times, dtype=float)
    if t.size == 0:
        raise TrajectoryError("no points")
    t = _check_times(t, t.size)
    k = len(names)
    pos = _check_field(positions, "positions", k, required=True)
    vel = _check_field(velocities, "velocities", k, required=False)
    acc = _check_field(accelerations, "accelerations", k, required=False)
    return _finish(arm_joint_names, order, t, pos, vel, acc, q_min, q_max)


def _finish(arm_joint_names, order, t, pos, vel, acc, q_min, q_max) -> ValidatedTrajectory:
    """The checks after the fields' own: accelerations need velocities, positions within limits."""
    arm = list(arm_joint_names)
    if acc is not None and vel is None:
        raise TrajectoryError("inconsistent fields: accelerations given without velocities")
    if order is not None:
        pos = pos[:, order]
        vel = None if vel is None else vel[:, order]
        acc = None if acc is None else acc[:, order]
    q_min = np.asarray(q_min, dtype=float)
    q_max = np.asarray(q_max, dtype=float)
    outside = (pos < q_min) | (pos > q_max)
    if np.any(outside):
        i, j = (int(v) for v in np.argwhere(outside)[0])
        raise TrajectoryError(
            f"position of {arm[j]} at point {i} is {pos[i, j]:.6g} rad, outside its limits "
            f"[{q_min[j]:.6g}, {q_max[j]:.6g}] rad")
    for arr in (t, pos, vel, acc):
        if arr is not None:
            arr.setflags(write=False)
    return ValidatedTrajectory(times=t, positions=pos, velocities=vel, accelerations=acc)


# --- one segment ---------------------------------------------------------------------------

def segment_coefficients(start: DesiredState | None, traj: ValidatedTrajectory, i: int,
                         duration: float) -> np.ndarray:
    """Coefficients of the segment ending at point ``i``.

    It starts at point ``i - 1`` (``start`` None) or at the desired state ``start``
    (the segment before the first point). The kind follows what point ``i`` (and the
    start point) give.
    """
    q1 = traj.positions[i]
    if start is None:
        q0 = traj.positions[i - 1]
        v0 = None if traj.velocities is None else traj.velocities[i - 1]
        a0 = None if traj.accelerations is None else traj.accelerations[i - 1]
    else:
        q0, v0, a0 = start.q, start.qdot, start.qddot
    if traj.velocities is None:
        return linear_coefficients(q0, q1, duration)
    v1 = traj.velocities[i]
    if traj.accelerations is None:
        return cubic_coefficients(q0, v0, q1, v1, duration)
    return quintic_coefficients(q0, v0, a0, q1, v1, traj.accelerations[i], duration)


#: Points copied per numpy call in ``stack_fields``: each call then holds the GIL for a
#: fraction of a millisecond, so another thread of the process (the controller's 1 kHz
#: loop) is not kept waiting behind one long copy.
STACK_BLOCK = 8192


def stack_fields(traj: ValidatedTrajectory, block: int = STACK_BLOCK) -> np.ndarray:
    """(M, F, n) the fields given (positions, then velocities, then accelerations) point after
    point, copied ``block`` points at a time: ``[i - 1 : i + 1]`` of it, as (2 F, n), is the
    boundary values E of the segment ending at point ``i`` in ``traj.form``'s order."""
    fields = [f for f in (traj.positions, traj.velocities, traj.accelerations) if f is not None]
    m, n = traj.positions.shape
    out = np.empty((m, len(fields), n))
    for lo in range(0, m, block):
        for k, field in enumerate(fields):
            out[lo:lo + block, k] = field[lo:lo + block]
    return out


# --- the whole trajectory in time ---------------------------------------------------------

class TrajectorySampler:
    """A validated trajectory anchored in time, sampled at absolute times in integer ns.

    ``start_ns``: the time its ``time_from_start`` counts from. ``activation_ns``,
    ``activation_state``: when it took over and the desired state at that instant; if the
    first point lies later, the first segment runs from that state to the first point.
    Times are kept relative to ``start_ns`` so that large (wall-clock) stamps lose no
    precision.
    """

    def __init__(self, traj: ValidatedTrajectory, start_ns: int, activation_ns: int,
                 activation_state: DesiredState):
        self.trajectory = traj
        self.start_ns = int(start_ns)
        self._times = traj.times  # relative to start [s], (M,)
        activation = (int(activation_ns) - self.start_ns) * 1e-9
        lead = float(self._times[0]) - activation
        self._lead_in = None
        if lead > 0:
            self._lead_in = (activation, segment_coefficients(activation_state, traj, 0, lead))
        self._form = traj.form
        self._values = traj.point_values
        self._built = (-1, None)  # (i, coefficients of the segment ending at point i): the last one built
        self._last_coeffs = hold_coefficients(traj.positions[-1])
        z = np.zeros(traj.positions.shape[1])
        self._first_coeffs = point_coefficients(
            traj.positions[0], z if traj.velocities is None else traj.velocities[0],
            z if traj.accelerations is None else traj.accelerations[0])

    @property
    def end_ns(self) -> int:
        """Absolute time of the last point [ns]."""
        return self.start_ns + int(round(self.trajectory.duration * 1e9))

    def finished(self, t_ns: int) -> bool:
        return self.relative(t_ns) >= self._times[-1]

    def relative(self, t_ns: int) -> float:
        """Seconds since ``start_ns``."""
        return (int(t_ns) - self.start_ns) * 1e-9

    def segment_at(self, t_ns: int) -> tuple[np.ndarray, float]:
        """The polynomial in force at ``t_ns`` and the time into it: (coeffs (6, n), t [s]).

        Holding (after the end, or at the first point when there is no lead-in) is a
        polynomial too, so ``evaluate_polynomial(*segment_at(t))`` is the desired state.
        """
        t = self.relative(t_ns)
        times = self._times
        if t >= times[-1]:
            return self._last_coeffs, 0.0
        if t < times[0]:
            if self._lead_in is not None:
                t0, coeffs = self._lead_in
                return coeffs, max(t - t0, 0.0)
            return self._first_coeffs, 0.0
        i = int(np.searchsorted(times, t, side="right"))  # times[i-1] <= t < times[i]
        built_i, coeffs = self._built
        if built_i != i:
            boundary = self._values[i - 1:i + 1].reshape(self._form.rows, -1)
            coeffs = self._form.matrix(float(times[i]) - float(times[i - 1])) @ boundary
            self._built = (i, coeffs)
        return coeffs, t - float(times[i - 1])

    def sample(self, t_ns: int) -> DesiredState:
        """Desired state at absolute time ``t_ns`` [ns]."""
        return DesiredState(*evaluate_polynomial(*self.segment_at(t_ns)))



def late_start_jump(traj: ValidatedTrajectory, start_ns: int, activation_ns: int, at_start: DesiredState,
                    current: DesiredState) -> np.ndarray:
    """(6,) [rad] how far the set-point jumps when ``traj``, due to start at ``start_ns``, takes
    over late, at ``activation_ns``: its position then, had it taken over on time from the
    desired state at its start ``at_start`` (lead-in included), minus the current desired
    position ``current.q``. Zeros when not late.

    Past the first point that is the trajectory's own sample at ``activation_ns`` (the jump the
    sampler makes); before it, the part of the lead-in skipped (the sampler then runs a
    shortened lead-in from ``current``, asking for that much more speed), none when the
    lead-in continues the motion it replaces.
    """
    if activation_ns <= start_ns:
        return np.zeros_like(current.q)
    on_time = TrajectorySampler(traj, start_ns, start_ns, at_start)
    return on_time.sample(activation_ns).q - current.q


def check_late_start(traj: ValidatedTrajectory, start_ns: int, activation_ns: int, at_start: DesiredState,
                     current: DesiredState, tolerance: float, joint_names) -> None:
    """TrajectoryError when ``late_start_jump`` exceeds ``tolerance`` [rad] on a joint: the
    message names the joint, the jump, how late it took over and the tolerance."""
    jump = late_start_jump(traj, start_ns, activation_ns, at_start, current)
    worst = int(np.argmax(np.abs(jump)))
    if abs(jump[worst]) > tolerance:
        raise StaleTrajectory(
            f"it took over {(activation_ns - start_ns) * 1e-6:.1f} ms after its start (stamp "
            f"{start_ns * 1e-9:.6f} s, controller's time {activation_ns * 1e-9:.6f} s), where its set-point "
            f"is {jump[worst]:+.4f} rad from the current one on {joint_names[worst]} (more than "
            f"late_start_tolerance {tolerance:g} rad)")
