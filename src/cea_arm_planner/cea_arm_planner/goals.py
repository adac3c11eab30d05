"""Checks on what the planner is asked: joint goals, Cartesian goals, the measured start.

Each check returns clean numpy values or raises ``GoalError`` (a ValueError) whose text
is the reason the planner reports in its ERROR status. No ROS import here: the node
hands in plain numbers taken from the messages.
"""

from __future__ import annotations

import math

import numpy as np

from cea_arm_model import N_JOINTS, ArmParams
from cea_arm_model.cartesian import workspace_shell
from cea_arm_model.checks import joint_vector


class GoalError(ValueError):
    """A goal (or the state it would start from) the planner refuses; str() is the reason,
    ``kind`` its class (the planner counts refusals by kind on /diagnostics)."""

    def __init__(self, message: str, kind: str = "invalid_goal"):
        super().__init__(message)
        self.kind = kind


def _joint_vector(values, name: str) -> np.ndarray:
    """``values`` as a float (6,) array (``cea_arm_model.checks.joint_vector``), or GoalError."""
    try:
        return joint_vector(values, name)
    except ValueError as err:
        raise GoalError(str(err)) from err


def _finite_vector(values, name: str, length: int) -> np.ndarray:
    """``values`` as a float (length,) array, or GoalError naming the wrong length / NaN."""
    try:
        arr = np.asarray(list(values), dtype=float)
    except (TypeError, ValueError) as err:
        raise GoalError(f"{name}: expected {length} numbers ({err})") from err
    if arr.shape != (length,):
        raise GoalError(f"{name}: expected {length} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        bad = [int(i) for i in np.flatnonzero(~np.isfinite(arr))]
        raise GoalError(f"{name}: holds NaN or infinite values (at index {bad})")
    return arr


def _outside_limits(params: ArmParams, q: np.ndarray, tolerance: float = 0.0) -> list[str]:
    """Descriptions of every joint of q (6,) outside [q_min - tol, q_max + tol]."""
    out = []
    for j, name in enumerate(params.joint_names):
        lo, hi = params.q_min[j] - tolerance, params.q_max[j] + tolerance
        if not lo <= q[j] <= hi:
            out.append(f"{name}={q[j]:.4f} rad not in [{params.q_min[j]:.4f}, {params.q_max[j]:.4f}]")
    return out


def validate_joint_goal(params: ArmParams, positions, duration: float, velocities=(), accelerations=()) -> tuple[np.ndarray, float]:
    """Check a joint goal: 6 finite positions inside the joint limits, a duration >= 0 [s].

    ``velocities`` / ``accelerations`` of the goal point must be empty or all zero: the
    planner plans rest-to-rest moves. Returns (q_goal (6,) [rad], duration [s];
    0 means minimum time).
    """
    q_goal = _joint_vector(positions, "joint_goal positions")
    for field_name, values in (("velocities", velocities), ("accelerations", accelerations)):
        values = list(values)
        if values and (len(values) != N_JOINTS or not all(v == 0.0 for v in values)):
            raise GoalError(f"joint_goal {field_name}: must be empty or {N_JOINTS} zeros (moves are rest-to-rest)")
    if not (math.isfinite(duration) and duration >= 0.0):
        raise GoalError(f"joint_goal time_from_start: must be >= 0 s (0 = minimum time), got {duration!r}")
    outside = _outside_limits(params, q_goal)
    if outside:
        raise GoalError("joint_goal outside the joint limits: " + "; ".join(outside), "outside_limits")
    return q_goal, float(duration)


def near_limit_warning(params: ArmParams, q_path, margin: float) -> tuple[str, list[str]]:
    """('' or a warning, the joints it names): each joint a plan brings closer than ``margin``
    [rad] to one of its limits.

    ``q_path`` (n, 6) [rad]: the plan's samples, the measured start first. A joint counts when
    its smallest distance to a limit along the plan is below ``margin`` and below its distance
    to that same limit at the start: a goal on (or next to) a limit, where the controller's
    tracking error (up to ``TRACKING_TOLERANCE``, 0.05 rad) overshoots onto the hard stop; a
    joint that already rests there and stays, or moves away, does not. The plan is still sent
    (the report's own goals q_df and q_i lie on limits): the planner warns. ``margin`` 0 turns
    it off.
    """
    if margin <= 0.0:
        return "", []
    q = np.atleast_2d(np.asarray(q_path, dtype=float))
    out, names = [], []
    for j, name in enumerate(params.joint_names):
        for side, limit, distance in (("lower", params.q_min[j], q[:, j] - params.q_min[j]),
                                      ("upper", params.q_max[j], params.q_max[j] - q[:, j])):
            k = int(np.argmin(distance))
            if distance[k] < margin and distance[k] < distance[0]:
                names.append(name)
                out.append(f"{name} to {q[k, j]:.4f} rad, {max(distance[k], 0.0):.4f} rad from its {side} "
                           f"limit {limit:.4f}")
                break
    if not out:
        return "", []
    return (f"within limit_margin {margin:g} rad of a joint limit: " + "; ".join(out)
            + " (the tracking error can reach the hard stop)"), names


def validate_start(params: ArmParams, q_measured, tolerance: float) -> np.ndarray:
    """The measured configuration (6,) as a plan's start, clipped into the joint limits.

    A state up to ``tolerance`` [rad] outside a limit (sensor noise, a joint resting on
    its limit) is clipped onto it; further out the planner refuses to plan from it.
    """
    if q_measured is None:
        raise GoalError("no joint_states received yet: cannot plan without the current state", "no_state")
    q = _joint_vector(q_measured, "measured joint state")
    outside = _outside_limits(params, q, tolerance)
    if outside:
        raise GoalError(f"current state outside the joint limits (by more than {tolerance} rad): " + "; ".join(outside),
                        "start_outside_limits")
    return np.clip(q, params.q_min, params.q_max)


def validate_cartesian_goal(params: ArmParams, point, frame_id: str, base_frame: str) -> np.ndarray:
    """Check a Cartesian goal: frame '' or ``base_frame``, 3 finite coordinates, inside
    the shell of positions the tool can reach (``cea_arm_model.cartesian.workspace_shell``,
    joint limits ignored).

    Returns x_goal (3,) [m] in frame 0. Reachability along the line inside the joint
    limits is decided later, by planning it.
    """
    if frame_id not in ("", base_frame):
        raise GoalError(f"cartesian_goal frame_id '{frame_id}': expected '{base_frame}' (or empty for it)")
    x_goal = _finite_vector(point, "cartesian_goal point", 3)
    centre, inner, outer = workspace_shell(params)
    distance = float(np.linalg.norm(x_goal - centre))
    if not inner <= distance <= outer:
        raise GoalError(
            f"cartesian_goal ({x_goal[0]:.4f}, {x_goal[1]:.4f}, {x_goal[2]:.4f}) m is outside the reachable "
            f"workspace: {distance:.4f} m from the shoulder O_2, reachable is {inner:.4f} to {outer:.4f} m",
            "unreachable")
    return x_goal
