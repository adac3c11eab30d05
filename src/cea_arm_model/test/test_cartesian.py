"""Cartesian straight lines (report Q9-Q11, doc/robot.md item 3): sampling and the closed-loop
planner (the report's open-loop method is tested in cea_arm_report). Numbers come from doc/reference.md; tolerances are a little
under the last digit doc/reference.md prints unless stated."""

import numpy as np
import pytest

from cea_arm_model import (
    CartesianPlan,
    line_samples,
    plan_cartesian_line,
    tool_position,
)
from cea_arm_model.cartesian import (
    reachability_problem,
    segment_distance,
    workspace_shell,
)
from cea_arm_model.inverse_kinematics import reach_problem

# The report's line (doc/robot.md, "The scenarios of the report").
Q_I = np.array([-np.pi / 2, 0.0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
X_START = np.array([-0.1, -0.7, 0.3])
X_GOAL = np.array([0.64, -0.10, 1.14])
PERIOD = 1e-3


@pytest.fixture(scope="module")
def report_plan(params):
    return plan_cartesian_line(params, X_GOAL, Q_I)


def test_line_samples_report_line():
    t, x = line_samples(X_START, X_GOAL, 1.0, PERIOD)
    assert len(t) == 1271 and x.shape == (1271, 3)  # doc/reference.md Q9
    length = np.linalg.norm(X_GOAL - X_START)
    assert length == pytest.approx(1.2701, abs=0.8e-4)
    np.testing.assert_allclose(t, np.arange(1271) * PERIOD, rtol=0, atol=1e-15)
    assert np.array_equal(x[0], X_START) and np.array_equal(x[-1], X_GOAL)
    steps = np.linalg.norm(np.diff(x, axis=0), axis=1)
    np.testing.assert_allclose(steps, length / 1270, rtol=1e-9)  # constant speed
    assert abs(length / t[-1] - 1.0) <= 0.5 / 1270  # within half a sample of 1 m/s
    assert np.max(segment_distance(x, X_START, X_GOAL)) < 1e-12


def test_line_samples_ramp_starts_and_ends_at_rest():
    ramp = 0.2
    t, x = line_samples(X_START, X_GOAL, 1.0, PERIOD, ramp_time=ramp)
    length = np.linalg.norm(X_GOAL - X_START)
    assert np.array_equal(x[0], X_START) and np.array_equal(x[-1], X_GOAL)
    assert t[-1] == pytest.approx(length / 1.0 + ramp, abs=PERIOD)
    s = (x - X_START) @ (X_GOAL - X_START) / length
    v = np.diff(s) / PERIOD  # finite differences of the arc length
    assert np.all(v >= 0)
    assert v[0] < 1e-4 and v[-1] < 1e-4  # rest at both ends (v ~ t^3 near them)
    assert v.max() == pytest.approx(1.0, rel=1e-3)
    acc = np.diff(v) / PERIOD
    # quintic blend: peak acceleration 1.875 V / T_r; C2 means no jump in acceleration
    assert np.abs(acc).max() == pytest.approx(1.875 / ramp, rel=1e-2)
    assert np.abs(np.diff(acc)).max() < 1.0  # [m/s^2] per sample, smooth


def test_closed_loop_report_line_inside_limits_and_on_the_line(params, report_plan):
    plan = report_plan
    assert isinstance(plan, CartesianPlan)
    assert plan.ok, plan.reason
    assert plan.reason == ""
    assert len(plan.t) == 1271
    assert plan.max_path_error < 1e-4  # issue 2: within 0.1 mm
    assert plan.limit_margin >= 0.0  # q_i has joint 5 exactly on its limit; never beyond
    assert np.all(plan.q >= params.q_min) and np.all(plan.q <= params.q_max)
    np.testing.assert_array_equal(plan.q[0], Q_I)
    # the achieved positions are what forward kinematics says for the planned q
    np.testing.assert_allclose(plan.x, tool_position(params, plan.q), atol=1e-12)
    np.testing.assert_allclose(plan.path_error, segment_distance(plan.x, X_START, X_GOAL), atol=1e-15)
    assert np.linalg.norm(plan.x[-1] - X_GOAL) < 1e-4


def test_closed_loop_compiled_kernel_matches_numpy_path(params, report_plan):
    slow = plan_cartesian_line(params, X_GOAL, Q_I, use_numba=False)
    assert slow.ok
    np.testing.assert_allclose(slow.q, report_plan.q, atol=1e-9)
    np.testing.assert_allclose(slow.qdot, report_plan.qdot, atol=1e-8)


def test_qdot_and_qddot_consistent_with_q(params, report_plan):
    plan = report_plan
    # q_k+1 = q_k + T qdot_k (+ refinement, none needed on this line): forward differences
    assert plan.refine_iterations == 0
    np.testing.assert_allclose(np.diff(plan.q, axis=0) / PERIOD, plan.qdot[:-1], atol=1e-9)
    # central differences of q differ from qdot by at most T/2 * max|qddot| (Taylor)
    central = (plan.q[2:] - plan.q[:-2]) / (2 * PERIOD)
    bound = 0.5 * PERIOD * np.abs(plan.qddot).max() + 1e-9
    assert np.abs(central - plan.qdot[1:-1]).max() <= bound
    # qddot: interior central differences of qdot
    np.testing.assert_allclose(plan.qddot[1:-1], (plan.qdot[2:] - plan.qdot[:-2]) / (2 * PERIOD), atol=1e-9)


def test_closed_loop_with_ramp_is_rest_to_rest(params):
    plan = plan_cartesian_line(params, X_GOAL, Q_I, ramp_time=0.3)
    assert plan.ok, plan.reason
    assert plan.max_path_error < 1e-4 and plan.limit_margin >= 0
    assert np.abs(plan.qdot[[0, -1]]).max() < 1e-3
    assert np.abs(plan.qddot[[0, -1]]).max() < 0.1


def test_more_refinement_when_sampled_coarsely(params):
    """At 10 ms the Euler step leaves errors above the tolerance; refinement removes them."""
    plan = plan_cartesian_line(params, X_GOAL, Q_I, sample_period=1e-2, refine_tol=1e-5)
    assert plan.ok, plan.reason
    assert plan.refine_iterations > 0
    assert plan.max_path_error < 1e-5


def test_unreachable_goals_are_refused_with_reason(params):
    centre, inner, outer = workspace_shell(params)
    assert outer == pytest.approx(0.7 + 0.2 + 0.1) and inner == pytest.approx(0.7 - 0.2 - 0.1)
    far = plan_cartesian_line(params, [2.0, 0.0, 0.5], Q_I)
    assert not far.ok and "outside the reachable workspace" in far.reason
    assert far.q.shape == (0, 6)
    through_base = plan_cartesian_line(params, centre + [0.1, 0.0, 0.0], Q_I)
    assert not through_base.ok and "inner ball" in through_base.reason
    assert reachability_problem(params, X_START, X_GOAL) == ""
    # one diagnosis: the planner's reason for a goal outside the shell is the IK results' one
    assert far.reason == reach_problem(params, [2.0, 0.0, 0.5], "x_goal") != ""


def test_limit_violation_and_non_convergence_are_reported(params):
    no_avoidance = plan_cartesian_line(params, X_GOAL, Q_I, alpha=0.0)
    assert not no_avoidance.ok
    assert "joint 5 leaves its lower limit" in no_avoidance.reason
    assert no_avoidance.limit_margin < 0
    assert len(no_avoidance.t) == 1271  # the whole (violating) plan is returned
    no_refinement = plan_cartesian_line(params, X_GOAL, Q_I, refine_tol=1e-13, max_refine_iter=0)
    assert not no_refinement.ok and "did not converge" in no_refinement.reason
    outside = plan_cartesian_line(params, X_GOAL, Q_I + np.array([0, 0, 0, 0, -0.1, 0]))
    assert not outside.ok and "q_start outside the joint limits: joint 5" in outside.reason


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"x_goal": [np.nan, 0.0, 1.0]}, "x_goal"),
        ({"x_goal": [0.1, 0.2]}, "x_goal"),
        ({"q_start": np.zeros(5)}, "q_start"),
        ({"q_start": np.full(6, np.inf)}, "q_start"),
        ({"speed": 0.0}, "speed"),
        ({"speed": -1.0}, "speed"),
        ({"sample_period": 0.0}, "sample_period"),
        ({"sample_period": np.nan}, "sample_period"),
        ({"ramp_time": -0.1}, "ramp_time"),
        ({"alpha": -1.0}, "alpha"),
        ({"refine_tol": 0.0}, "refine_tol"),
        ({"max_refine_iter": 1.5}, "max_refine_iter"),
        ({"feedback_gain": 2500.0}, "feedback_gain"),
    ],
)
def test_bad_input_raises_value_error(params, kwargs, match):
    args = {"x_goal": X_GOAL, "q_start": Q_I, **kwargs}
    with pytest.raises(ValueError, match=match):
        plan_cartesian_line(params, args.pop("x_goal"), args.pop("q_start"), **args)


def test_line_samples_bad_input():
    with pytest.raises(ValueError, match="x_start"):
        line_samples([np.nan, 0, 0], X_GOAL)
    with pytest.raises(ValueError, match="speed"):
        line_samples(X_START, X_GOAL, speed=0.0)
    with pytest.raises(ValueError, match="sample_period"):
        line_samples(X_START, X_GOAL, sample_period=-1e-3)


def test_segment_distance_identities():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=3), rng.normal(size=3)
    s = rng.uniform(0, 1, size=20)
    on = a + s[:, None] * (b - a)
    np.testing.assert_allclose(segment_distance(on, a, b), 0.0, atol=1e-12)
    n = np.cross(b - a, rng.normal(size=3))
    n /= np.linalg.norm(n)
    np.testing.assert_allclose(segment_distance(on + 0.01 * n, a, b), 0.01, rtol=1e-9)
    beyond = b + 0.5 * (b - a)  # past the end: the distance to the end point
    assert segment_distance(beyond[None], a, b)[0] == pytest.approx(0.5 * np.linalg.norm(b - a))
    assert segment_distance(on, a, a) == pytest.approx(np.linalg.norm(on - a, axis=1))
