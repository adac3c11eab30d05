"""Inverse-kinematics results say when their q lies outside the joint limits and when the
target lies outside the shell the tool can reach (doc/robot.md: limits; MDH lengths d3, r4, rE;
the report's two cases are tested in cea_arm_report).
Expected values come from the joint limits and frames of the model, computed here."""

import numpy as np
import pytest

from cea_arm_model import READY, solve_ik_position, tool_position
from cea_arm_model.inverse_kinematics import limit_margins, limit_problem, reach_problem, workspace_shell
from cea_arm_model.kinematics import link_frames


def _outside(params, q):
    return [j for j in range(6) if not params.q_min[j] <= q[j] <= params.q_max[j]]


def test_random_configurations(params, rng):
    """Targets a configuration reaches lie in the shell; the solution's limit verdict matches."""
    q_box = rng.uniform(params.q_min, params.q_max, size=(40, 6))
    q_wide = rng.uniform(params.q_min - 1.0, params.q_max + 1.0, size=(40, 6))
    for q_true, q_start in zip(q_box, q_wide):
        x = tool_position(params, q_true)
        assert reach_problem(params, x) == ""
        res = solve_ik_position(params, x, q_start, method="dls", max_iter=200)
        assert res.target_reachable
        assert res.within_limits == (not _outside(params, res.q))
        assert limit_problem(params, res.q) == res.outside_limits
        assert (limit_margins(params, res.q).min() >= 0) == res.within_limits


def test_shell_from_the_frames(params, rng):
    """Centre O_2 = origin of frame 2 (any q: it does not move with q1 or q2); radii from the MDH
    lengths; no configuration puts O_E outside them."""
    centre, inner, outer = workspace_shell(params)
    q = rng.uniform(-np.pi, np.pi, size=(2000, 6))
    np.testing.assert_allclose(link_frames(params, q)[:, 1, :3, 3], np.broadcast_to(centre, (2000, 3)), atol=1e-12)
    d3, r4, r_e = params.d[2], abs(params.r[3]), abs(params.r[6])
    assert (inner, outer) == pytest.approx((abs(d3 - r4 - r_e), d3 + r4 + r_e))
    dist = np.linalg.norm(tool_position(params, q) - centre, axis=1)
    assert dist.max() <= outer + 1e-12 and dist.min() >= inner - 1e-12


@pytest.mark.parametrize("radius_factor, words", [(1.2, "outside the reachable workspace"),
                                                  (0.5, "inside the unreachable inner ball")])
def test_target_outside_the_shell_is_said(params, radius_factor, words):
    centre, inner, outer = workspace_shell(params)
    direction = np.array([0.6, -0.48, 0.64])  # a unit vector
    radius = outer * radius_factor if radius_factor > 1 else inner * radius_factor
    x = centre + radius * direction
    res = solve_ik_position(params, x, params.configuration(READY), method="dls", max_iter=50)
    assert not res.converged and not res.target_reachable
    assert words in res.outside_reach and f"|x_des - O_2| = {radius:.4f} m" in res.outside_reach
    assert res.outside_reach in res.reason  # the non-convergence says why
    assert res.within_limits == (not _outside(params, res.q))


def test_limit_problem_names_each_joint(params):
    q = params.q_mid.copy()
    assert limit_problem(params, q) == ""
    assert limit_problem(params, params.q_min) == "" and limit_problem(params, params.q_max) == ""
    q[1] = params.q_max[1] + 0.25
    q[4] = params.q_min[4] - 0.5
    text = limit_problem(params, q)
    assert text.split("; ") == [
        f"joint 2 = {q[1]:.4f} rad above its upper limit {params.q_max[1]:.4f} (by 0.2500 rad)",
        f"joint 5 = {q[4]:.4f} rad below its lower limit {params.q_min[4]:.4f} (by 0.5000 rad)",
    ]
