"""Conversion of sampled plans to the arrays of a JointTrajectory (no ROS)."""

import numpy as np
import pytest

from cea_arm_planner.trajectory_arrays import join_seconds, split_seconds, trajectory_arrays


def test_split_and_join_round_trip_to_the_nanosecond():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, 5.0, 200))
    sec, nanosec = split_seconds(t)
    assert np.all((nanosec >= 0) & (nanosec < 1_000_000_000))
    np.testing.assert_allclose(join_seconds(sec, nanosec), t, rtol=0, atol=0.5e-9)


def test_rounding_up_carries_into_the_seconds():
    sec, nanosec = split_seconds([0.9999999999, 2.0])
    assert sec.tolist() == [1, 2] and nanosec.tolist() == [0, 0]


def test_arrays_keep_the_samples():
    t = np.linspace(0.0, 1.0, 11)
    q = np.arange(66.0).reshape(11, 6)
    arrays = trajectory_arrays(t, q, -q, 2 * q)
    assert len(arrays) == 11
    np.testing.assert_array_equal(arrays.positions, q)
    np.testing.assert_array_equal(arrays.velocities, -q)
    np.testing.assert_array_equal(arrays.accelerations, 2 * q)


def test_times_that_collapse_on_rounding_are_refused():
    q = np.zeros((3, 6))
    with pytest.raises(ValueError, match="not strictly increasing at sample 2"):
        trajectory_arrays([0.0, 1.0, 1.0 + 1e-12], q, q, q)


@pytest.mark.parametrize(
    "t, q, match",
    [
        ([0.0, 1.0], np.zeros((3, 6)), r"q: expected shape \(2, 6\)"),
        ([0.0, -1.0], np.zeros((2, 6)), "finite times >= 0"),
        ([0.0, 1.0], np.full((2, 6), np.nan), "q: holds NaN"),
    ],
)
def test_malformed_plans_are_refused(t, q, match):
    with pytest.raises(ValueError, match=match):
        trajectory_arrays(t, q, np.zeros((2, 6)), np.zeros((2, 6)))


def test_join_uses_the_one_nanoseconds_to_seconds_rule():
    from cea_arm_ros.messages import ns_to_seconds

    sec, nanosec = np.array([0, 1, 123_456, 3]), np.array([1, 999_999_999, 5, 500_000_000])
    expected = [ns_to_seconds(int(s) * 1_000_000_000 + int(n)) for s, n in zip(sec, nanosec)]
    assert join_seconds(sec, nanosec).tolist() == expected
