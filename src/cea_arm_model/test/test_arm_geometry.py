"""arm_geometry: the drawn arm against forward kinematics, and the colour and trail rules."""

import numpy as np
import pytest

from cea_arm_model import forward_kinematics, link_frames, load_params, tool_position
from cea_arm_model.arm_geometry import (
    N_PATH,
    TRAIL_ALPHA_MIN,
    arm_pose,
    limit_colour,
    limit_margin,
    reach,
    sample_indices,
    tool_path,
    trail_alpha,
)

PARAMS = load_params()


def random_q(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(PARAMS.q_min, PARAMS.q_max, size=(n, 6))


def test_origins_and_tool_are_the_forward_kinematics_frames():
    q = random_q(50)
    pose = arm_pose(PARAMS, q)
    frames = link_frames(PARAMS, q)
    np.testing.assert_allclose(pose.origins[:, 0], 0.0, atol=0.0)
    np.testing.assert_allclose(pose.origins[:, 1:], frames[:, :, :3, 3], atol=1e-12)
    np.testing.assert_allclose(pose.tool, forward_kinematics(PARAMS, q)[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(pose.axes, frames[:, :6, :3, 2], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pose.axes, axis=-1), 1.0, atol=1e-12)


def test_single_configuration_equals_its_batch_row():
    q = random_q(3, seed=1)
    batch = arm_pose(PARAMS, q)
    one = arm_pose(PARAMS, q[2])
    assert one.path.shape == (N_PATH, 3) and one.colours.shape == (6, 4)
    np.testing.assert_allclose(one.path, batch.path[2], atol=0.0)
    np.testing.assert_allclose(one.margin, batch.margin[2], atol=0.0)


def test_path_goes_d_along_x_then_r_along_z_between_origins():
    q = random_q(20, seed=2)
    pose = arm_pose(PARAMS, q)
    frames = link_frames(PARAMS, q)
    x_prev = np.concatenate([np.broadcast_to([1.0, 0.0, 0.0], (20, 1, 3)), frames[:, :-1, :3, 0]], axis=1)
    for k in range(1, 8):
        np.testing.assert_allclose(pose.path[:, 2 * k], pose.origins[:, k], atol=0.0)
        corner = pose.path[:, 2 * k - 1]
        np.testing.assert_allclose(corner - pose.origins[:, k - 1], PARAMS.d[k - 1] * x_prev[:, k - 1], atol=1e-12)
        np.testing.assert_allclose(pose.origins[:, k] - corner, PARAMS.r[k - 1] * frames[:, k - 1, :3, 2], atol=1e-12)


def test_margin_is_one_at_mid_range_and_zero_at_and_past_the_limits():
    np.testing.assert_allclose(limit_margin(PARAMS, PARAMS.q_mid), 1.0, atol=1e-12)
    np.testing.assert_allclose(limit_margin(PARAMS, PARAMS.q_min), 0.0, atol=1e-12)
    np.testing.assert_allclose(limit_margin(PARAMS, PARAMS.q_max), 0.0, atol=1e-12)
    np.testing.assert_allclose(limit_margin(PARAMS, PARAMS.q_max + 0.1), 0.0, atol=0.0)
    quarter = PARAMS.q_min + (PARAMS.q_max - PARAMS.q_min) / 4
    np.testing.assert_allclose(limit_margin(PARAMS, quarter), 0.5, atol=1e-12)


def test_colour_endpoints_and_monotone():
    np.testing.assert_allclose(limit_colour(1.0), [0.0, 1.0, 0.0, 1.0], atol=0.0)
    np.testing.assert_allclose(limit_colour(0.0), [1.0, 0.0, 0.0, 1.0], atol=0.0)
    np.testing.assert_allclose(limit_colour(0.5), [1.0, 1.0, 0.0, 1.0], atol=0.0)
    rgba = limit_colour(np.linspace(0.0, 1.0, 101))
    assert np.all(np.diff(rgba[:, 0]) <= 0.0) and np.all(np.diff(rgba[:, 1]) >= 0.0)
    assert np.all(np.diff(rgba[:, 1] - rgba[:, 0]) > 0.0)   # strictly greener as the margin grows
    for bad in (1.5, -0.1, np.nan):
        with pytest.raises(ValueError, match="margin"):
            limit_colour(bad)


def test_pose_colours_follow_the_margin():
    pose = arm_pose(PARAMS, random_q(10, seed=3))
    np.testing.assert_allclose(pose.colours, limit_colour(pose.margin), atol=0.0)


def test_trail_alpha_fades_from_the_oldest():
    a = trail_alpha(30)
    assert a[0] == pytest.approx(TRAIL_ALPHA_MIN) and a[-1] == 1.0 and np.all(np.diff(a) > 0)
    assert trail_alpha(1).tolist() == [1.0] and trail_alpha(0).shape == (0,)


def test_tool_path_thins_keeping_the_ends():
    q = random_q(1001, seed=4)
    idx = sample_indices(1001, 200)
    assert idx[0] == 0 and idx[-1] == 1000 and len(idx) <= 200 and np.all(np.diff(idx) > 0)
    np.testing.assert_allclose(tool_path(PARAMS, q, 200), tool_position(PARAMS, q[idx]), atol=0.0)
    np.testing.assert_array_equal(sample_indices(5, 200), np.arange(5))
    with pytest.raises(ValueError, match="max_points"):
        sample_indices(10, 1)


def test_reach_is_the_sum_of_the_mdh_lengths():
    assert reach(PARAMS) == pytest.approx(0.7 + 0.5 + 0.2 + 0.1)   # doc/robot.md: d3, r1, r4, rE
