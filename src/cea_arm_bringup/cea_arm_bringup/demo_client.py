"""The demo's own ROS node: sends the scenario's goals to the planner and follows the run.

Node ``cea_arm_demo`` (relative topics, so a namespace moves it with its arm):
publishes ``joint_goal`` (trajectory_msgs/JointTrajectoryPoint) and ``cartesian_goal``
(geometry_msgs/PointStamped); subscribes to ``planner_status``
(diagnostic_msgs/DiagnosticStatus), ``planned_trajectory`` (to know each plan's
duration when the status does not carry it) and ``/clock`` (the simulator's time,
polled: the executor never wakes for it). Callbacks only store what came; the demo's main
loop reads it. ``GraphObserver``, its base, is all the demo's robot part needs (``--part robot``:
it sends nothing, it watches the graph).
"""

from __future__ import annotations

import re

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_ros import qos
from cea_arm_ros.messages import duration_from_seconds, to_seconds
from cea_arm_ros.polled import passive_subscription, take_newest

_NUMBER = re.compile(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


def status_duration(status: DiagnosticStatus) -> float | None:
    """The plan's duration [s] from an OK status: its ``duration`` value, if it has one."""
    for kv in status.values:
        if kv.key == "duration":
            match = _NUMBER.search(kv.value)
            if match:
                return float(match.group())
    return None


class GraphObserver(Node):
    """A node that reads the ROS graph only: who subscribes to a topic, which nodes are up."""

    def subscribers_of(self, topic: str) -> set:
        """Node names subscribed to ``topic`` (relative names resolved in this node's namespace)."""
        name = self.resolve_topic_name(topic)
        return {info.node_name for info in self.get_subscriptions_info_by_topic(name)}

    def publishers_of(self, topic: str) -> set:
        """Node names publishing on ``topic`` (relative names resolved in this node's namespace)."""
        name = self.resolve_topic_name(topic)
        return {info.node_name for info in self.get_publishers_info_by_topic(name)}

    def node_names(self) -> set:
        """Names of the nodes in this node's namespace (this one included)."""
        here = self.get_namespace()
        return {name for name, namespace in self.get_node_names_and_namespaces() if namespace == here}


class ScenarioClient(GraphObserver):
    """Goals out, planner status and simulated time in (see the module docstring)."""

    NAME = "cea_arm_demo"

    def __init__(self):
        super().__init__(self.NAME)
        self.joint_goal_pub = self.create_publisher(JointTrajectoryPoint, "joint_goal", qos.JOINT_GOAL)
        self.cartesian_goal_pub = self.create_publisher(PointStamped, "cartesian_goal", qos.CARTESIAN_GOAL)
        self.statuses: list = []  # every planner_status received, in order
        self.trajectories: list = []  # every planned_trajectory received, in order
        self._clock_raw: bytes | None = None  # newest /clock, still serialised (decoded when read)
        self.create_subscription(DiagnosticStatus, "planner_status", self.statuses.append, qos.PLANNER_STATUS)
        self.create_subscription(JointTrajectory, "planned_trajectory", self.trajectories.append,
                                 qos.PLANNED_TRAJECTORY)
        # /clock comes at 1 kHz: polled (depth 1 keeps the newest), so that the demo's own CPU
        # use stays small and the two cores go to the simulator and the controller.
        self._clock_sub = passive_subscription(
            self, Clock, "/clock", qos.CLOCK, raw=True)

    def refresh_clock(self) -> None:
        """Take the newest ``/clock`` received (``sim_time`` then reads it)."""
        newest = take_newest(self._clock_sub)
        if newest is not None:
            self._clock_raw = newest

    @property
    def sim_time(self) -> float | None:
        """The ``/clock`` [s] taken by the last ``refresh_clock`` (None before the first)."""
        if self._clock_raw is None:
            return None
        msg = deserialize_message(self._clock_raw, Clock)
        return to_seconds(msg.clock)

    def send_joint_goal(self, goal: np.ndarray, duration: float) -> None:
        """``joint_goal``: positions (6,) [rad], ``time_from_start`` = duration [s] (0 = minimum time)."""
        self.joint_goal_pub.publish(
            JointTrajectoryPoint(positions=[float(v) for v in goal], time_from_start=duration_from_seconds(duration)))

    def send_cartesian_goal(self, target: np.ndarray, frame_id: str = "base") -> None:
        """``cartesian_goal``: tool position (3,) [m] in the base frame 0."""
        msg = PointStamped()
        msg.header.frame_id = frame_id
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in target)
        self.cartesian_goal_pub.publish(msg)
