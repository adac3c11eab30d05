"""The streams' QoS profiles (cea_arm_ros.qos): the settings each stream has always had."""

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cea_arm_ros import qos

RELIABLE_10 = ("JOINT_STATES", "EFFORT_COMMANDS", "TRACKING_ERROR", "JOINT_TRAJECTORY", "JOINT_GOAL",
               "CARTESIAN_GOAL", "DIAGNOSTICS")


@pytest.mark.parametrize("name", RELIABLE_10)
def test_depth_ten_streams_are_what_an_integer_depth_gives(name):
    profile = getattr(qos, name)
    assert profile == QoSProfile(depth=10)  # what create_publisher(type, topic, 10) used
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.durability == DurabilityPolicy.VOLATILE
    assert profile.history == HistoryPolicy.KEEP_LAST


def test_newest_only_readers_and_clock():
    assert qos.JOINT_STATES_NEWEST == QoSProfile(depth=1)
    for profile in (qos.JOINT_STATES_POLLED, qos.CLOCK):
        assert profile.depth == 1 and profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert profile.durability == DurabilityPolicy.VOLATILE


def test_the_trajectory_writer_keeps_one_plan():
    """The planner's writer: reliable and volatile as its readers' profile, one sample of history (qos docstring)."""
    assert qos.JOINT_TRAJECTORY_WRITER == qos.with_depth(qos.JOINT_TRAJECTORY, 1)
    assert qos.JOINT_TRAJECTORY_WRITER.reliability == ReliabilityPolicy.RELIABLE


def test_with_depth_copies():
    deep = qos.with_depth(qos.CLOCK, 500)
    assert deep.depth == 500 and deep.reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos.CLOCK.depth == 1, "the shared profile must not change"
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="depth: expected an integer >= 1"):
            qos.with_depth(qos.CLOCK, bad)


def test_planner_status_is_latched_and_goal_readers_are_deep():
    assert qos.PLANNER_STATUS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.PLANNER_STATUS.reliability == ReliabilityPolicy.RELIABLE
    assert qos.PLANNER_STATUS.depth == 100
    # A reader of the goal topics is compatible with their publishers' profile and deeper.
    for goal in (qos.JOINT_GOAL, qos.CARTESIAN_GOAL):
        assert qos.GOAL_INTAKE.reliability == goal.reliability and qos.GOAL_INTAKE.durability == goal.durability
        assert qos.GOAL_INTAKE.depth > goal.depth


@pytest.mark.parametrize("name", ("JOINT_STATES_WRITER", "EFFORT_COMMANDS_WRITER", "TRACKING_ERROR_WRITER"))
def test_the_1khz_writers_keep_their_history_for_a_late_recorder(name):
    profile = getattr(qos, name)
    assert profile.depth == qos.RECORDED_HISTORY and profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
