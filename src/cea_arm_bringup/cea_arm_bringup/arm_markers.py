"""Node ``cea_arm_markers``: the arm in 3D without TF, and the robot description.

* ``arm_markers`` (visualization_msgs/MarkerArray, frame ``base``): the links (a line strip
  along the MDH path), the joint axes (arrows along z_i) and joints (spheres at O_i), each
  joint coloured by its distance to its limits (green far, red at a limit), the tool (a
  sphere at O_E) and a fading trail of its path, the planned motion's tool path (FK of the
  newest ``planned_trajectory``'s points: the planner's copy of each plan the controller took;
  transient local, so a view started later draws the last plan) and the newest goal (``cartesian_goal``, or the FK
  tool position of a ``joint_goal``). RViz and Foxglove's 3D panel draw it in the fixed
  frame ``base`` with no TF. Every marker's stamp is the stamp of the ``joint_states`` it
  draws, so a recorded frame can be checked against forward kinematics of that state.
* ``robot_description`` (std_msgs/String): the installed URDF
  (``share/cea_arm_bringup/urdf/cea_arm.urdf``), published once, reliable and transient
  local with depth 1 as robot_state_publisher offers it, so a late subscriber gets it.
* ``/tf`` and ``/tf_static`` (tf2_msgs/TFMessage), robot_state_publisher's job, from the
  same URDF (``cea_arm_model.urdf_tree``): the fixed joints once on ``/tf_static``, the
  revolute joints' transforms with each frame on ``/tf``, stamped with the state's stamp;
  frame names are the URDF's links, with ``frame_prefix`` before them.

``joint_states`` (1 kHz) is a passive subscription (best effort, depth 1): the executor
never wakes for it; a steady-clock timer at ``rate`` takes the newest state and
publishes one frame when it is new (nothing while the simulator stands still). The
geometry is ``cea_arm_model.arm_geometry`` (pure); this module only builds messages.
Its health goes to ``/diagnostics`` (``cea_arm_ros.diagnostics``; values in ``_fill_diagnostics``).
"""

from __future__ import annotations

import collections
import math
import sys
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Point, PointStamped, TransformStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from cea_arm_model import load_params, tool_position
from cea_arm_model.arm_geometry import (
    GOAL_RGBA, LINK_RGBA, PLAN_RGBA, TOOL_RGBA, arm_pose, reach, tool_path, trail_alpha,
)
from cea_arm_model.urdf_tree import MOVING_TYPES, joint_transform, read_joints, rotation_to_quaternion
from cea_arm_ros import node_main, qos
from cea_arm_ros.diagnostics import Diagnostics, Threshold, threshold_parameters
from cea_arm_ros.parameters import Param, ParameterSpec, at_least, positive
from cea_arm_ros.polled import passive_subscription, take_newest

from .wire_template import WireTemplate

#: /diagnostics thresholds (parameters diagnostics.<key>.warn / .error).
THRESHOLDS = (
    Threshold("frame_rate_fraction", 0.5, 0.0, "the frames published per second over the last period as a "
              "fraction of rate, judged only while every timer tick found a new joint_states", below=True),
)

PARAMETERS = ParameterSpec(
    Param("rate", float, 30.0, "marker frames per second [Hz] at most (steady clock); one per new joint_states",
          read_only=True, validator=positive),
    Param("trail_length", int, 90, "tool trail length (points, one per published frame), >= 2",
          read_only=True, validator=at_least(2)),
    Param("plan_points", int, 100, "most points drawn of a planned motion's tool path, >= 2",
          read_only=True, validator=at_least(2)),
    Param("urdf", str, "", "URDF file published on robot_description; empty: the installed "
          "share/cea_arm_bringup/urdf/cea_arm.urdf", read_only=True),
    Param("publish_robot_description", bool, True, "publish the URDF on robot_description; false where "
          "robot_state_publisher publishes it (the stack's launch file decides: one publisher)", read_only=True),
    Param("publish_tf", bool, True, "publish the URDF's transforms on /tf (revolute joints, with each frame) and "
          "/tf_static (fixed joints), as robot_state_publisher does; false where robot_state_publisher runs",
          read_only=True),
    Param("frame_prefix", str, "", "prefix of every frame name on /tf and /tf_static (robot_state_publisher's "
          "frame_prefix), e.g. 'arm1/' for several arms on one /tf", read_only=True),
    *threshold_parameters(THRESHOLDS),
)

FRAME = "base"
URDF_RELATIVE = Path("urdf") / "cea_arm.urdf"

#: Sizes as fractions of the arm's reach (sum of the MDH lengths, 1.5 m here).
LINK_WIDTH, JOINT_SIZE, AXIS_LENGTH, TOOL_SIZE, TRAIL_WIDTH = 1 / 30, 1 / 15, 1 / 8, 1 / 20, 1 / 150


def installed_urdf() -> Path:
    """``share/cea_arm_bringup/urdf/cea_arm.urdf`` of the installed package."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("cea_arm_bringup")) / URDF_RELATIVE


def _rgba(values) -> ColorRGBA:
    r, g, b, a = (float(v) for v in values)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _points(xyz: np.ndarray) -> list:
    return [Point(x=x, y=y, z=z) for x, y, z in np.asarray(xyz, dtype=float).tolist()]


def _marker(ns: str, marker_id: int, kind: int, size: float, rgba) -> Marker:
    m = Marker()
    m.header.frame_id = FRAME
    m.ns, m.id, m.type, m.action = ns, marker_id, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = float(size)
    m.color = _rgba(rgba)
    return m


class MarkerBuilder:
    """Builds the MarkerArray of successive poses (``cea_arm_model.arm_geometry.ArmPose``), keeping
    the tool trail (the last ``trail_length`` tool positions); sizes from ``scale`` [m].

    ``build`` returns the message (the markers are made once and updated in place: an array
    returned by ``build`` changes with the next call); ``serialized`` returns the same
    message's serialized bytes, ready to publish, by rewriting the numbers of a
    ``WireTemplate`` (remade only when the plan or the goal changes), without converting
    the message from Python. Each call adds the pose's tool point to the trail; the trail
    always has ``trail_length`` points (until that many poses came, the first tool point
    stands for the older ones: a line of zero length there), so its structure never changes.
    """

    def __init__(self, scale: float, trail_length: int):
        self.scale = scale
        self.plan: Marker | None = None
        self.goal: Marker | None = None
        self.links = _marker("links", 0, Marker.LINE_STRIP, LINK_WIDTH * scale, LINK_RGBA)
        self.joints = _marker("joints", 0, Marker.SPHERE_LIST, JOINT_SIZE * scale, LINK_RGBA)
        self.joints.colors = [_rgba(LINK_RGBA) for _ in range(6)]
        self.axes = []
        for i in range(6):
            arrow = _marker("joint_axes", i, Marker.ARROW, 0.0, LINK_RGBA)
            arrow.scale.x, arrow.scale.y = 0.25 * JOINT_SIZE * scale, 0.5 * JOINT_SIZE * scale
            arrow.scale.z = 0.3 * AXIS_LENGTH * scale
            arrow.points = [Point(), Point()]
            self.axes.append(arrow)
        self.tool = _marker("tool", 0, Marker.SPHERE, TOOL_SIZE * scale, TOOL_RGBA)
        self.trail = _marker("trail", 0, Marker.LINE_STRIP, TRAIL_WIDTH * scale, TOOL_RGBA)
        self._trail_points = collections.deque(maxlen=int(trail_length))   # tool positions (3,) [m]
        self.trail.colors = [_rgba((*TOOL_RGBA[:3], a)) for a in trail_alpha(int(trail_length))]
        self._version = 0                              # changes with the plan and the goal
        self._template: WireTemplate | None = None
        self._template_version = None

    def set_plan(self, path: np.ndarray) -> None:
        """The planned tool path (K, 3) [m]; K < 2 removes it."""
        self._version += 1
        if len(path) < 2:
            self.plan = None
            return
        self.plan = _marker("plan", 0, Marker.LINE_STRIP, TRAIL_WIDTH * self.scale, PLAN_RGBA)
        self.plan.points = _points(path)

    def set_goal(self, position: np.ndarray) -> None:
        """The goal tool position (3,) [m]."""
        self._version += 1
        self.goal = _marker("goal", 0, Marker.SPHERE, 2 * TOOL_SIZE * self.scale, GOAL_RGBA)
        self.goal.pose.position = _points(np.reshape(position, (1, 3)))[0]

    def _values(self, pose) -> dict:
        """The numbers of one frame: {"links", "joints", "axes", "tool", "trail"} points (.., 3) [m]
        and "colours" (12, 4) (joints, then axes); adds the tool point to the trail."""
        tool = np.array(pose.tool, dtype=float)
        while len(self._trail_points) < self._trail_points.maxlen - 1:
            self._trail_points.append(tool)
        self._trail_points.append(tool)
        origins = pose.origins[1:7]
        colours = np.asarray(pose.colours, dtype=float)
        return {"links": pose.path, "joints": origins, "colours": np.concatenate([colours, colours]),
                "axes": np.stack([origins, origins + AXIS_LENGTH * self.scale * pose.axes], axis=1),
                "tool": np.reshape(pose.tool, (1, 3)), "trail": np.array(self._trail_points)}

    def _markers(self) -> list:
        markers = [self.links, self.joints, *self.axes, self.tool, self.trail]
        return markers + [m for m in (self.plan, self.goal) if m is not None]

    def _message(self, values: dict, stamp) -> MarkerArray:
        """The MarkerArray holding ``values`` at ``stamp``."""
        self.links.points = _points(values["links"])
        self.joints.points = _points(values["joints"])
        for i, (arrow, colour) in enumerate(zip(self.axes, values["colours"][:6].tolist())):
            arrow.points = _points(values["axes"][i])
            arrow.color = _rgba(colour)
            self.joints.colors[i] = _rgba(colour)
        self.tool.pose.position = _points(values["tool"])[0]
        self.trail.points = _points(values["trail"])
        markers = self._markers()
        for m in markers:                              # each its own stamp object (template slots)
            m.header.stamp.sec, m.header.stamp.nanosec = stamp.sec, stamp.nanosec
        return MarkerArray(markers=markers)

    def _slots(self) -> dict:
        """{slot: (kind, [(object, attribute), ...])} of the fields that change from frame to frame:
        the stamps, the colours (joints, then axes) and every point coordinate, in ``_points_of``'s order."""
        xyz = (lambda points: [(p, a) for p in points for a in "xyz"])
        rgba = (lambda colours: [(c, a) for c in colours for a in "rgba"])
        markers = self._markers()
        points = self.links.points + self.joints.points + [p for a in self.axes for p in a.points]
        points += [self.tool.pose.position] + self.trail.points
        return {
            "sec": ("int32", [(m.header.stamp, "sec") for m in markers]),
            "nanosec": ("uint32", [(m.header.stamp, "nanosec") for m in markers]),
            "colours": ("float32", rgba(self.joints.colors) + rgba([a.color for a in self.axes])),
            "points": ("float64", xyz(points)),
        }

    def _points_of(self, values: dict) -> np.ndarray:
        """The point coordinates of ``values`` in the order of the "points" slot, (K, 3) [m]."""
        parts = [values[k] for k in ("links", "joints", "axes", "tool", "trail")]
        return np.concatenate([np.reshape(p, (-1, 3)) for p in parts])

    def build(self, pose, stamp) -> MarkerArray:
        """Markers of ``pose`` (one configuration) at ``stamp`` (builtin_interfaces/Time)."""
        return self._message(self._values(pose), stamp)

    def serialized(self, pose, stamp) -> bytes:
        """``serialize_message(build(pose, stamp))``, from the template when its structure holds."""
        values = self._values(pose)
        if self._template is None or self._version != self._template_version:
            msg = self._message(values, stamp)
            self._template, self._template_version = WireTemplate(msg, self._slots()), self._version
            return self._template.tobytes()
        template = self._template
        n = len(self._markers())
        template.fill("sec", np.full(n, stamp.sec))
        template.fill("nanosec", np.full(n, stamp.nanosec))
        template.fill("colours", values["colours"])
        template.fill("points", self._points_of(values))
        return template.tobytes()


def transform_stamped(parent: str, child: str, pose: np.ndarray, stamp) -> TransformStamped:
    """``child``'s frame in ``parent``'s, ``pose`` (4, 4) [m], as a TransformStamped at ``stamp``."""
    msg = TransformStamped(child_frame_id=child)
    msg.header.frame_id = parent
    msg.header.stamp = stamp
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = (float(v) for v in pose[:3, 3])
    r.x, r.y, r.z, r.w = (float(v) for v in rotation_to_quaternion(pose[:3, :3]))
    return msg


class TransformPublisher:
    """robot_state_publisher's /tf and /tf_static for ``joints`` (``cea_arm_model.urdf_tree``):
    the fixed joints once, on /tf_static (transient local, stamped when sent); the moving ones
    on /tf with each ``publish``."""

    def __init__(self, node: Node, joints, prefix: str = ""):
        self.moving = [j for j in joints if j.kind in MOVING_TYPES]
        self.prefix = prefix
        self._tf = node.create_publisher(TFMessage, "/tf", qos.TF)
        self._static = node.create_publisher(TFMessage, "/tf_static", qos.TF_STATIC)
        now = node.get_clock().now().to_msg()
        self._static.publish(TFMessage(transforms=[
            transform_stamped(prefix + j.parent, prefix + j.child, joint_transform(j), now)
            for j in joints if j.kind not in MOVING_TYPES]))

    def publish(self, positions: dict, stamp) -> None:
        """The moving joints at ``positions`` ({joint name: q [rad]}), stamped ``stamp``."""
        self._tf.publish(TFMessage(transforms=[
            transform_stamped(self.prefix + j.parent, self.prefix + j.child, joint_transform(j, positions[j.name]),
                              stamp)
            for j in self.moving]))


class ArmMarkers(Node):
    """Node ``cea_arm_markers``: ``joint_states`` -> ``arm_markers``; publishes ``robot_description``."""

    def __init__(self, **kwargs):
        super().__init__("cea_arm_markers", **kwargs)
        values = PARAMETERS.declare(self)
        urdf = Path(values["urdf"]) if values["urdf"] else installed_urdf()
        if (values["publish_robot_description"] or values["publish_tf"]) and not urdf.is_file():
            raise ValueError(f"urdf: no URDF file at {urdf} (build and install cea_arm_bringup, or regenerate it: "
                             f"python3 -m cea_arm_model.urdf -o {urdf})")
        self.params = load_params()
        self.joint_names = list(self.params.joint_names)
        self.builder = MarkerBuilder(reach(self.params), int(values["trail_length"]))
        self.plan_points = int(values["plan_points"])
        self.rate = float(values["rate"])
        self.frames_published = 0
        self.states_seen = 0             # new joint_states taken (a stamp not seen before)
        self.states_ignored = 0          # of which refused (joint names, sizes, non-finite)
        self.ticks = 0                   # timer ticks
        self.idle_ticks = 0              # ticks that found no new joint_states
        self._state_taken = None         # steady time the newest new state was taken [s]
        self._period_start = (time.monotonic(), 0, 0)   # (steady time [s], ticks, idle ticks) at the last status
        self._last_stamp = None
        urdf_text = urdf.read_text() if values["publish_robot_description"] or values["publish_tf"] else ""
        self._description_pub = None
        if values["publish_robot_description"]:
            self._description_pub = self.create_publisher(String, "robot_description", qos.ROBOT_DESCRIPTION)
            self._description_pub.publish(String(data=urdf_text))
        self._transforms = None
        if values["publish_tf"]:
            self._transforms = TransformPublisher(self, read_joints(urdf_text), values["frame_prefix"])
        self._markers_pub = self.create_publisher(MarkerArray, "arm_markers", qos.ARM_MARKERS)
        self._states = passive_subscription(self, JointState, "joint_states", qos.JOINT_STATES_POLLED)
        self.create_subscription(JointTrajectory, "planned_trajectory", self._on_trajectory, qos.PLANNED_TRAJECTORY)
        self.create_subscription(JointTrajectoryPoint, "joint_goal", self._on_joint_goal, qos.JOINT_GOAL)
        self.create_subscription(PointStamped, "cartesian_goal", self._on_cartesian_goal, qos.CARTESIAN_GOAL)
        self.create_timer(1.0 / self.rate, self.publish_frame, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.health = Diagnostics(self, "markers", self._fill_diagnostics, THRESHOLDS)
        description = (f"robot_description from {urdf}" if values["publish_robot_description"]
                       else "robot_description not published here (publish_robot_description false)")
        self.get_logger().info(f"{description}; arm_markers at up to {values['rate']} Hz in frame '{FRAME}'")

    def _joint_order(self, names, what: str):
        """Indices of joint1..joint6 in ``names``, or None (logged) when one is missing."""
        names = list(names)
        try:
            return [names.index(j) for j in self.joint_names]
        except ValueError:
            self.get_logger().warning(f"{what} ignored: joint names {names}, expected {self.joint_names}",
                                      throttle_duration_sec=2.0)
            return None

    def _positions(self, values, order, n: int, what: str):
        """``values`` (n finite numbers) reordered by ``order``, or None (logged)."""
        q = np.asarray(values, dtype=float)
        if len(q) != n or not np.all(np.isfinite(q)):
            self.get_logger().warning(f"{what} ignored: positions {q.tolist()}, expected {n} finite values",
                                      throttle_duration_sec=2.0)
            return None
        return q[order]

    def publish_frame(self) -> bool:
        """Take the newest joint_states; publish its frame if it is new. True if published."""
        self.ticks += 1
        msg = take_newest(self._states)
        if msg is None or msg.header.stamp == self._last_stamp:
            self.idle_ticks += 1
            return False
        self.states_seen += 1
        self._state_taken = time.monotonic()
        order = self._joint_order(msg.name, "joint_states")
        q = None if order is None else self._positions(msg.position, order, len(msg.name), "joint_states")
        if q is None:
            self.states_ignored += 1
            return False
        self._last_stamp = msg.header.stamp
        self._markers_pub.publish(self.builder.serialized(arm_pose(self.params, q), msg.header.stamp))
        if self._transforms is not None:
            self._transforms.publish(dict(zip(self.joint_names, q.tolist())), msg.header.stamp)
        self.frames_published += 1
        return True

    def _fill_diagnostics(self, status) -> None:
        """/diagnostics: frames and states (counters), the frame rate of the last period [Hz] against
        ``rate``, the newest state's age [s, steady clock; nan before the first], robot_description."""
        now = time.monotonic()
        start, ticks, idle = self._period_start
        self._period_start = (now, self.ticks, self.idle_ticks)
        frames = status.counter("frames_published", self.frames_published)
        frame_rate = frames / max(now - start, 1e-9)
        status.add("frame_rate", frame_rate)
        status.add("rate", self.rate)
        # States keep coming when every tick of the period found a new one: then a frame rate
        # below rate is this node's own (starved timer, refused states), not a slow simulator.
        keep_coming = self.ticks > ticks and self.idle_ticks == idle
        status.add("states_keep_coming", keep_coming)
        status.add("frame_rate_fraction", frame_rate / self.rate, "frame_rate_fraction" if keep_coming else None)
        status.counter("states_seen", self.states_seen)
        status.counter("states_ignored", self.states_ignored)
        status.add("newest_state_age", math.nan if self._state_taken is None else now - self._state_taken)
        status.add("robot_description", self._description_pub is not None)
        status.add("tf", self._transforms is not None)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        if not msg.points:
            self.builder.set_plan(np.zeros((0, 3)))
            return
        order = self._joint_order(msg.joint_names, "planned_trajectory")
        if order is None:
            return
        rows = [self._positions(p.positions, order, len(msg.joint_names), "planned_trajectory") for p in msg.points]
        if any(r is None for r in rows):
            return
        self.builder.set_plan(tool_path(self.params, np.array(rows), self.plan_points))

    def _on_joint_goal(self, msg: JointTrajectoryPoint) -> None:
        q = self._positions(msg.positions, list(range(6)), 6, "joint_goal")
        if q is not None:
            self.builder.set_goal(tool_position(self.params, q))

    def _on_cartesian_goal(self, msg: PointStamped) -> None:
        p = np.array([msg.point.x, msg.point.y, msg.point.z])
        if not np.all(np.isfinite(p)):
            self.get_logger().warning(f"cartesian_goal ignored: {p.tolist()} is not finite")
            return
        self.builder.set_goal(p)


def main(args=None) -> int:
    node_main.command_line(args, "arm_markers [--ros-args -p rate:=30.0 ...]", __doc__, PARAMETERS)
    node_main.init(args)
    return node_main.run(ArmMarkers, "cea_arm_markers")


if __name__ == "__main__":
    sys.exit(main())
