"""The report's open-loop line (Q10-Q11): Newton IK per sample, then the null-space
avoidance along those samples integrated open loop. Numbers come from doc/reference.md;
tolerances a little under the last digit it prints; inputs from the report's scenario."""

import numpy as np
import pytest

from cea_arm_model import tool_position
from cea_arm_model.cartesian import limit_margins
from cea_arm_report.open_loop import open_loop_with_alpha, plan_line_open_loop
from cea_arm_report.scenario import load_report_scenario

SC = load_report_scenario()
# The report's line: from q_i's tool point, as the scenario gives it.
Q_I, X_START, X_GOAL = SC.q_i, SC.line_start, SC.line_end


@pytest.fixture(scope="module")
def open_loop(params):
    return plan_line_open_loop(params, X_START, X_GOAL, Q_I, alpha=1.0)


def test_q10_unconstrained_joint5_minimum(params, open_loop):
    assert open_loop.ik_converged
    assert open_loop.q_ik[:, 4].min() == pytest.approx(-1.9007, abs=0.8e-4)
    # the IK itself follows the line within its 1 mm tolerance
    assert np.max(np.linalg.norm(tool_position(params, open_loop.q_ik) - open_loop.x_des, axis=1)) < 1e-3


def test_q11_report_open_loop_method(params, open_loop):
    margins = limit_margins(params, open_loop.q)
    worst_joint = int(np.argmin(margins.min(axis=0)))
    assert worst_joint == 4  # joint 5 still leaves its range
    assert -margins.min() == pytest.approx(0.050, abs=0.8e-3)  # doc/reference.md: 0.050 rad past
    assert open_loop.max_path_error == pytest.approx(0.078, abs=0.8e-3)  # doc/reference.md: up to 78 mm


def test_open_loop_with_alpha_equals_a_fresh_plan(params, open_loop):
    """Re-integrating the same IK samples with another alpha is the report's method at that alpha."""
    again = open_loop_with_alpha(params, open_loop, 5.0)
    fresh = plan_line_open_loop(params, X_START, X_GOAL, Q_I, alpha=5.0)
    assert again.alpha == fresh.alpha == 5.0
    for name in ("t", "x_des", "xdot_des", "q_ik", "q", "qdot", "x", "path_error"):
        np.testing.assert_allclose(getattr(again, name), getattr(fresh, name), rtol=0, atol=1e-12, err_msg=name)
    same = open_loop_with_alpha(params, open_loop, 1.0)
    np.testing.assert_allclose(same.q, open_loop.q, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="alpha"):
        open_loop_with_alpha(params, open_loop, -1.0)
