"""Reading serialized JointTrajectory messages with numpy (cea_arm_ros.trajectory_cdr), against
rclpy's own serializer (the independent implementation) on seeded random messages."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_ros.trajectory_cdr import POINT_FIELDS, TooManyPoints, TrajectoryCdrError, decode_joint_trajectory


def _random_message(rng, uniform: bool) -> JointTrajectory:
    msg = JointTrajectory(joint_names=["j" * int(rng.integers(1, 5)) + str(i) for i in range(int(rng.integers(0, 7)))])
    msg.header.frame_id = "f" * int(rng.integers(0, 6))
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(rng.integers(0, 100)), int(rng.integers(0, 10**9))
    k = int(rng.integers(0, 8))
    counts = [int(rng.integers(0, k + 1)) for _ in POINT_FIELDS]
    for _ in range(int(rng.integers(0, 8))):
        c = counts if uniform else [int(rng.integers(0, 4)) for _ in POINT_FIELDS]
        msg.points.append(JointTrajectoryPoint(
            **{f: rng.normal(size=n).tolist() for f, n in zip(POINT_FIELDS, c)},
            time_from_start=Duration(sec=int(rng.integers(-5, 100)), nanosec=int(rng.integers(0, 10**9)))))
    return msg


def _assert_same(msg, decoded):
    assert decoded.joint_names == list(msg.joint_names)
    assert decoded.frame_id == msg.header.frame_id
    assert decoded.stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    assert decoded.n_points == len(msg.points)
    for i, p in enumerate(msg.points):
        assert decoded.times_ns[i] == p.time_from_start.sec * 10**9 + p.time_from_start.nanosec
        for f in POINT_FIELDS:
            if decoded.uniform:
                got = decoded.fields[f][i] if decoded.fields[f] is not None else np.empty(0)
            else:
                got = decoded.points[i][f]
            np.testing.assert_array_equal(got, np.array(getattr(p, f)), err_msg=f"point {i} {f}")


@pytest.mark.parametrize("uniform", [True, False])
def test_random_messages_read_as_rclpy_wrote_them(uniform):
    rng = np.random.default_rng(0 if uniform else 1)
    vectorised = 0
    for _ in range(300):
        msg = _random_message(rng, uniform)
        decoded = decode_joint_trajectory(serialize_message(msg))
        _assert_same(msg, decoded)
        vectorised += decoded.uniform
    if uniform:
        assert vectorised == 300, "points with the same counts must be read as strided arrays"


@pytest.mark.parametrize("fields", [("positions",), ("positions", "velocities"),
                                    ("positions", "velocities", "accelerations"), POINT_FIELDS])
def test_a_long_uniform_trajectory_is_read_vectorised(fields):
    """Every alignment case of a 6-joint point: sizes that keep, flip or alternate the 8-byte phase."""
    rng = np.random.default_rng(2)
    m = 257
    values = {f: rng.normal(size=(m, 6)) for f in fields}
    msg = JointTrajectory(joint_names=[f"joint{k}" for k in range(1, 7)])
    msg.points = [JointTrajectoryPoint(**{f: values[f][i].tolist() for f in fields},
                                       time_from_start=Duration(sec=i // 100, nanosec=(i % 100) * 10_000_000))
                  for i in range(m)]
    decoded = decode_joint_trajectory(serialize_message(msg))
    assert decoded.uniform
    for f in POINT_FIELDS:
        if f in fields:
            np.testing.assert_array_equal(decoded.fields[f], values[f])
        else:
            assert decoded.fields[f] is None
    np.testing.assert_array_equal(decoded.times_ns, [(i // 100) * 10**9 + (i % 100) * 10**7 for i in range(m)])


def test_bad_bytes_are_refused_with_where():
    msg = JointTrajectory(joint_names=["a", "b"])
    msg.points = [JointTrajectoryPoint(positions=[1.0, 2.0]) for _ in range(3)]
    data = serialize_message(msg)
    with pytest.raises(TrajectoryCdrError, match="truncated"):
        decode_joint_trajectory(data[:60])
    with pytest.raises(TrajectoryCdrError, match="unsupported CDR encapsulation"):
        decode_joint_trajectory(b"\x00\x07" + data[2:])
    with pytest.raises(TrajectoryCdrError, match="no encapsulation header"):
        decode_joint_trajectory(b"\x00")
    with pytest.raises(TooManyPoints, match="3 points, more than the limit of 2"):
        decode_joint_trajectory(data, max_points=2)
    assert decode_joint_trajectory(data, max_points=3).n_points == 3
