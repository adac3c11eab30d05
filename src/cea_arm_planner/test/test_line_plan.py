"""Cartesian lines through the model's closed-loop IK, with the planner's acceptance checks."""

import numpy as np
import pytest

from cea_arm_model import forward_kinematics, load_params
from cea_arm_planner.goals import GoalError
from cea_arm_planner.line_plan import plan_line

PARAMS = load_params()
# doc/robot.md, Q9-Q11: from q_i (tool at (-0.1, -0.7, 0.3)) to (0.64, -0.10, 1.14).
Q_I = np.array([-np.pi / 2, 0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
X_GOAL = np.array([0.64, -0.10, 1.14])
OPTIONS = dict(speed=1.0, sample_period=1e-3, alpha=20.0, ramp_time=0.2, path_tolerance=1e-4)


def _distance_to_line(x, a, b):
    """|(x - a) x u| for unit u along a -> b: distance of points x (M, 3) to the infinite line."""
    u = (b - a) / np.linalg.norm(b - a)
    return np.linalg.norm(np.cross(x - a, u), axis=1)


def test_report_line_stays_on_the_line_inside_the_limits_and_ends_at_rest():
    line = plan_line(PARAMS, X_GOAL, Q_I, **OPTIONS)
    x = forward_kinematics(PARAMS, line.plan.q)[:, :3, 3]
    x_start = forward_kinematics(PARAMS, Q_I)[:3, 3]
    assert np.max(_distance_to_line(x, x_start, X_GOAL)) <= 1e-4
    np.testing.assert_allclose(x[-1], X_GOAL, atol=1e-4)
    assert np.all(line.plan.q >= PARAMS.q_min) and np.all(line.plan.q <= PARAMS.q_max)
    assert line.length == pytest.approx(np.linalg.norm(X_GOAL - x_start), abs=1e-9)
    # quintic speed ramps: the tool starts and stops at rest, cruising at 1 m/s
    assert line.duration == pytest.approx(line.length / 1.0 + 0.2, abs=1e-3)
    np.testing.assert_allclose(line.plan.qdot[[0, -1]], 0.0, atol=1e-3)
    assert line.torque.ok


def test_without_avoidance_joint5_leaves_its_limit_and_the_goal_is_refused():
    # doc/robot.md Q10: along the line the unconstrained IK takes joint 5 past -pi/2.
    with pytest.raises(GoalError, match="inside the joint limits: joint 5 leaves its lower limit"):
        plan_line(PARAMS, X_GOAL, Q_I, **{**OPTIONS, "alpha": 0.0})


def test_a_line_through_the_unreachable_inner_ball_is_refused():
    with pytest.raises(GoalError, match="inside the unreachable inner ball"):
        plan_line(PARAMS, np.array([0.0, 0.6, 0.3]), Q_I, **OPTIONS)


def test_a_path_tolerance_below_what_the_plan_achieves_is_refused():
    with pytest.raises(GoalError, match="leaves the line by"):
        plan_line(PARAMS, X_GOAL, Q_I, **{**OPTIONS, "path_tolerance": 1e-12})


def test_torques_beyond_the_limits_are_refused():
    with pytest.raises(GoalError, match="lower cartesian_speed or raise ramp_time"):
        plan_line(PARAMS, X_GOAL, Q_I, **{**OPTIONS, "speed": 3.0, "ramp_time": 0.005})
