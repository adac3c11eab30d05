"""The model's inverse kinematics on the report's two Q8 cases: each result says whether its
solution lies inside the joint limits, and the report's targets are reachable."""

import pytest

from cea_arm_model import solve_ik_position


def _outside(params, q):
    return [j for j in range(6) if not params.q_min[j] <= q[j] <= params.q_max[j]]


@pytest.mark.parametrize("case", [1, 2])
@pytest.mark.parametrize("method", ["newton", "gradient", "dls"])
def test_report_cases_say_whether_the_solution_is_inside_the_limits(params, scenario, case, method):
    res = solve_ik_position(params, scenario.ik_x_des[case - 1], scenario.ik_q0[case - 1], method=method,
                            tol=scenario.ik_tol, max_iter=scenario.ik_max_iter, step=scenario.ik_gradient_step)
    out = _outside(params, res.q)
    assert res.within_limits == (not out)
    for j in out:
        side = "below its lower" if res.q[j] < params.q_min[j] else "above its upper"
        by = params.q_min[j] - res.q[j] if res.q[j] < params.q_min[j] else res.q[j] - params.q_max[j]
        assert f"joint {j + 1} = {res.q[j]:.4f} rad {side} limit" in res.outside_limits
        assert f"(by {by:.4f} rad)" in res.outside_limits
    assert res.target_reachable and res.outside_reach == ""  # the report's targets are reachable
