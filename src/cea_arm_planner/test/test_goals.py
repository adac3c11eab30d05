"""Goal and start-state checks of the planner (no ROS)."""

import math

import numpy as np
import pytest

from cea_arm_model import load_params
from cea_arm_model import TRACKING_TOLERANCE
from cea_arm_report.scenario import load_report_scenario
from cea_arm_planner.goals import (
    GoalError,
    near_limit_warning,
    validate_cartesian_goal,
    validate_joint_goal,
    validate_start,
)

PARAMS = load_params()
# doc/robot.md: the report's configurations and its Q8 case-2 target.
Q_I = np.array([-np.pi / 2, 0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
Q_F = np.array([0, np.pi / 4, 0, np.pi / 2, np.pi / 2, 0])
X_GOAL = (0.64, -0.10, 1.14)


def test_good_joint_goal_passes_unchanged():
    q, duration = validate_joint_goal(PARAMS, Q_F.tolist(), 0.5, [], [0.0] * 6)
    np.testing.assert_array_equal(q, Q_F)
    assert duration == 0.5


def test_goal_on_the_limits_is_accepted():
    q, _ = validate_joint_goal(PARAMS, PARAMS.q_min.tolist(), 0.0)
    np.testing.assert_array_equal(q, PARAMS.q_min)


@pytest.mark.parametrize(
    "positions, duration, velocities, match",
    [
        (Q_F[:5], 0.0, [], r"joint_goal positions: expected shape \(6,\), got \(5,\) \(5 values for 6 joints\)"),
        (list(Q_F) + [0.0], 0.0, [],
         r"joint_goal positions: expected shape \(6,\), got \(7,\) \(7 values for 6 joints\)"),
        ([0, math.nan, 0, 0, 0, 0], 0.0, [], r"NaN or infinite values \(first at index \(1,\)\)"),
        ([0, 0, 0, 0, math.inf, 0], 0.0, [], "NaN or infinite"),
        ([0.5, 0, 0, 0, 0, 0], 0.0, [], r"outside the joint limits: joint1=0.5000 rad not in \[-3.1416, 0.0000\]"),
        (Q_F, -0.1, [], "time_from_start: must be >= 0"),
        (Q_F, math.nan, [], "time_from_start: must be >= 0"),
        (Q_F, 0.0, [0.1] * 6, "velocities: must be empty or 6 zeros"),
    ],
)
def test_bad_joint_goals_are_refused_with_their_reason(positions, duration, velocities, match):
    with pytest.raises(GoalError, match=match):
        validate_joint_goal(PARAMS, positions, duration, velocities)


def test_no_state_is_refused():
    with pytest.raises(GoalError, match="no joint_states received yet"):
        validate_start(PARAMS, None, 0.01)


def test_start_slightly_outside_is_clipped_onto_the_limit_and_far_outside_refused():
    q = Q_I.copy()
    q[4] -= 1e-3  # joint 5 rests on its lower limit at q_i; a little noise puts it past
    start = validate_start(PARAMS, q, 0.01)
    assert start[4] == PARAMS.q_min[4]
    np.testing.assert_array_equal(np.delete(start, 4), np.delete(q, 4))
    q[4] -= 0.1
    with pytest.raises(GoalError, match="current state outside the joint limits.*joint5"):
        validate_start(PARAMS, q, 0.01)


def test_good_cartesian_goal_in_base_frame_or_empty():
    for frame in ("", "base"):
        np.testing.assert_array_equal(validate_cartesian_goal(PARAMS, X_GOAL, frame, "base"), X_GOAL)


@pytest.mark.parametrize(
    "point, frame, match",
    [
        (X_GOAL, "tool", "frame_id 'tool': expected 'base'"),
        ((0.64, math.nan, 1.14), "", "NaN or infinite"),
        ((0.64, 1.14), "", "expected 3 values, got 2"),
        ((1.5, 0.0, 0.5), "", r"outside the reachable workspace: 1.5000 m from the shoulder"),
        ((0.0, 0.1, 0.6), "", r"outside the reachable workspace: 0.1414 m from the shoulder"),
    ],
)
def test_bad_cartesian_goals_are_refused_with_their_reason(point, frame, match):
    with pytest.raises(GoalError, match=match):
        validate_cartesian_goal(PARAMS, point, frame, "base")


# ----- goals on or near a joint limit: warned about ---------------------------------------------------
REPORT = load_report_scenario()
Q_MID = (PARAMS.q_min + PARAMS.q_max) / 2


def test_a_plan_onto_a_limit_is_warned_about_naming_the_joints_and_limits():
    # Q18's quintic q_di -> q_df ends joints 1 and 3 on their upper limit 0 (the report's numbers).
    warning, joints = near_limit_warning(PARAMS, [REPORT.q_di, REPORT.q_df], TRACKING_TOLERANCE)
    assert joints == ["joint1", "joint3"]
    assert warning == ("within limit_margin 0.05 rad of a joint limit: joint1 to 0.0000 rad, 0.0000 rad from its "
                       "upper limit 0.0000; joint3 to 0.0000 rad, 0.0000 rad from its upper limit 0.0000 "
                       "(the tracking error can reach the hard stop)")
    # from one limit to the other (joint 5 of q_i -> q_f: -pi/2 -> pi/2) counts too
    assert "joint5" in near_limit_warning(PARAMS, [Q_I, Q_F], TRACKING_TOLERANCE)[1]


@pytest.mark.parametrize("offset, warned", [(0.0, True), (0.049, True), (0.051, False), (0.5, False)])
def test_the_margin_is_the_parameter(offset, warned):
    goal = Q_MID.copy()
    goal[1] = PARAMS.q_max[1] - offset
    warning, joints = near_limit_warning(PARAMS, [Q_MID, goal], 0.05)
    assert (joints == ["joint2"]) is warned and bool(warning) is warned
    if warned:
        assert f"joint2 to {goal[1]:.4f} rad, {offset:.4f} rad from its upper limit {PARAMS.q_max[1]:.4f}" in warning
    assert near_limit_warning(PARAMS, [Q_MID, goal], 0.0) == ("", [])  # 0 turns it off


def test_a_joint_resting_on_a_limit_that_stays_or_leaves_is_not_warned_about():
    assert near_limit_warning(PARAMS, [REPORT.q_df, REPORT.q_df], TRACKING_TOLERANCE) == ("", [])
    assert near_limit_warning(PARAMS, [REPORT.q_df, Q_MID], TRACKING_TOLERANCE) == ("", [])


def _documented_joint_goals():
    """Every joint goal the READMEs show (``positions=[...]`` in Python, ``positions: [...]`` in YAML)."""
    import re
    from pathlib import Path

    repo = Path(__file__).resolve().parents[3]
    goals = []
    for doc in [repo / "README.md", *sorted(repo.glob("doc/*.md")), *sorted(repo.glob("src/*/README.md")),
                *sorted(repo.glob("src/*/doc/*.md"))]:
        for found in re.findall(r"positions(?:=|: )\[([-0-9., ]+)\]", doc.read_text()):
            goals.append((doc.relative_to(repo), [float(v) for v in found.split(",")]))
    return goals


def test_the_documented_example_goals_lie_inside_the_limits_with_margin():
    goals = _documented_joint_goals()
    assert len(goals) >= 2, goals  # the top README's and the planner README's
    for doc, goal in goals:
        q, _ = validate_joint_goal(PARAMS, goal, 0.0)
        margin = np.min(np.minimum(q - PARAMS.q_min, PARAMS.q_max - q))
        assert margin >= 2 * TRACKING_TOLERANCE, (doc, goal, margin)
        assert near_limit_warning(PARAMS, [REPORT.q_di, q], TRACKING_TOLERANCE) == ("", []), (doc, goal)
