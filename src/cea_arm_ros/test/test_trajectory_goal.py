"""cea_arm_ros.trajectory_goal without ROS traffic: a serialized FollowJointTrajectory goal
request decoded by the GoalTaker's steps gives the request's trajectory as the CDR bytes
rclpy serializes for it (the same rmw), and the rest of the goal unchanged."""

import uuid

import numpy as np
import pytest


def _request(n_points: int):
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTolerance
    from trajectory_msgs.msg import JointTrajectoryPoint
    from unique_identifier_msgs.msg import UUID

    request = FollowJointTrajectory.Impl.SendGoalService.Request(goal_id=UUID(uuid=list(uuid.uuid4().bytes)))
    goal = request.goal
    goal.trajectory.header.stamp.sec, goal.trajectory.header.stamp.nanosec = 12, 345
    goal.trajectory.header.frame_id = "base"
    goal.trajectory.joint_names = [f"joint{k}" for k in range(6, 0, -1)]
    rng = np.random.default_rng(7)
    for k in range(n_points):
        p = JointTrajectoryPoint(positions=rng.normal(size=6).tolist(), velocities=rng.normal(size=6).tolist())
        p.time_from_start.sec, p.time_from_start.nanosec = k, 1000 * k
        goal.trajectory.points.append(p)
    goal.path_tolerance = [JointTolerance(name="joint2", position=0.1, velocity=-1.0)]
    goal.goal_tolerance = [JointTolerance(name="joint5", position=0.02)]
    goal.goal_time_tolerance.sec, goal.goal_time_tolerance.nanosec = 1, 500
    return request


def test_a_decoded_goal_request_is_the_request():
    from control_msgs.action import FollowJointTrajectory
    from rclpy.serialization import serialize_message

    from cea_arm_ros.trajectory_cdr import decode_joint_trajectory
    from cea_arm_ros.trajectory_goal import GoalTaker

    taker = GoalTaker(FollowJointTrajectory)
    request = _request(5)
    taken = taker.decode(serialize_message(request), max_points=10)
    assert taken.n_points == 5
    # The CDR of the same trajectory (alignment padding aside, which rmw leaves unwritten).
    ours, rclpys = (decode_joint_trajectory(d) for d in (taken.trajectory_cdr,
                                                           serialize_message(request.goal.trajectory)))
    assert taken.trajectory_cdr.size == len(serialize_message(request.goal.trajectory))
    assert (ours.stamp_ns, ours.frame_id, ours.joint_names) == (12_000_000_345, "base", rclpys.joint_names)
    np.testing.assert_array_equal(ours.times_ns, rclpys.times_ns)
    for field in ("positions", "velocities"):
        np.testing.assert_array_equal(ours.fields[field], [getattr(p, field) for p in request.goal.trajectory.points])
    assert ours.fields["accelerations"] is None
    assert list(taken.goal_id.uuid) == list(request.goal_id.uuid)
    assert taken.goal.trajectory.points == []
    rest = request.goal
    rest.trajectory.points = []
    assert taken.goal == rest


@pytest.mark.parametrize("n_points", [3, 0])
def test_a_goal_with_more_points_than_the_limit_is_counted_not_serialized(n_points):
    from control_msgs.action import FollowJointTrajectory
    from rclpy.serialization import serialize_message

    from cea_arm_ros.trajectory_goal import GoalTaker

    taken = GoalTaker(FollowJointTrajectory).decode(serialize_message(_request(n_points)), max_points=2)
    assert taken.n_points == n_points
    assert (taken.trajectory_cdr is None) == (n_points > 2)
