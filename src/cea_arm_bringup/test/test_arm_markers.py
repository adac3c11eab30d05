"""The ``arm_markers`` node: its MarkerArray against forward kinematics, robot_description, refusals.

Unit tests build the messages from seeded random configurations and compare the marker
points with ``link_frames`` / ``forward_kinematics``; the node tests run ``sim``
(lockstep), the G(q) responder and ``arm_markers`` as processes and compare every
received frame with forward kinematics of the joint_states of the same stamp.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from cea_arm_model import forward_kinematics, link_frames, load_params, tool_position
from cea_arm_model.arm_geometry import arm_pose, limit_colour, reach, tool_path, trail_alpha
from cea_arm_bringup.arm_markers import FRAME, MarkerBuilder
from cea_arm_ros import qos
from cea_arm_ros.diagnostics import status_values
from cea_arm_ros.testing import diagnostics_of

PARAMS = load_params()
NAMES = list(PARAMS.joint_names)
MS = 1_000_000


def random_q(n, seed):
    return np.random.default_rng(seed).uniform(PARAMS.q_min, PARAMS.q_max, size=(n, 6))


def xyz(points) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in points])


def by_ns(array) -> dict:
    return {(m.ns, m.id): m for m in array.markers}


def check_against_kinematics(array, q) -> None:
    """Every marker of ``array`` where forward kinematics at ``q`` puts it (1e-9 m)."""
    frames = link_frames(PARAMS, q)
    origins = np.vstack([np.zeros(3), frames[:, :3, 3]])          # O_0, O_1..O_6, O_E
    m = by_ns(array)
    np.testing.assert_allclose(xyz(m["links", 0].points)[0::2], origins, atol=1e-9)
    np.testing.assert_allclose(xyz(m["joints", 0].points), origins[1:7], atol=1e-9)
    for i in range(6):
        start, end = xyz(m["joint_axes", i].points)
        np.testing.assert_allclose(start, origins[i + 1], atol=1e-9)
        direction = (end - start) / np.linalg.norm(end - start)
        np.testing.assert_allclose(direction, frames[i, :3, 2], atol=1e-9)
    tool = m["tool", 0].pose.position
    np.testing.assert_allclose([tool.x, tool.y, tool.z], forward_kinematics(PARAMS, q)[:3, 3], atol=1e-9)
    assert all(x.header.frame_id == FRAME for x in array.markers)


def test_markers_sit_on_the_forward_kinematics_frames():
    builder = MarkerBuilder(reach(PARAMS), 10)
    for k, q in enumerate(random_q(20, seed=0)):
        stamp = Time(sec=k, nanosec=5)
        array = builder.build(arm_pose(PARAMS, q), stamp)
        check_against_kinematics(array, q)
        assert all(x.header.stamp == stamp for x in array.markers)


def test_joint_colours_follow_the_limits():
    q = PARAMS.q_mid.copy()
    q[0], q[3] = PARAMS.q_min[0], PARAMS.q_max[3]       # joint 1 and joint 4 on a limit
    array = MarkerBuilder(reach(PARAMS), 10).build(arm_pose(PARAMS, q), Time())
    m = by_ns(array)
    colours = np.array([[c.r, c.g, c.b, c.a] for c in m["joints", 0].colors])
    red, green = limit_colour(0.0), limit_colour(1.0)
    np.testing.assert_allclose(colours[[0, 3]], [red, red], atol=1e-7)      # ColorRGBA holds float32
    np.testing.assert_allclose(colours[[1, 2, 4, 5]], [green] * 4, atol=1e-7)
    arrow = m["joint_axes", 0].color
    np.testing.assert_allclose([arrow.r, arrow.g, arrow.b, arrow.a], red, atol=1e-7)


def test_trail_plan_and_goal():
    q = random_q(40, seed=1)
    builder = MarkerBuilder(reach(PARAMS), 25)
    plan = random_q(500, seed=2)
    builder.set_plan(tool_path(PARAMS, plan, 100))
    builder.set_goal(tool_position(PARAMS, plan[-1]))
    # One pose so far: all 25 trail points at its tool point (a line of zero length).
    first = by_ns(builder.build(arm_pose(PARAMS, q[0]), Time()))
    np.testing.assert_allclose(xyz(first["trail", 0].points), np.tile(tool_position(PARAMS, q[0]), (25, 1)),
                               atol=1e-12)
    for row in q[1:10]:
        m = by_ns(builder.build(arm_pose(PARAMS, row), Time()))
    expected = np.vstack([np.tile(tool_position(PARAMS, q[0]), (16, 1)), tool_position(PARAMS, q[1:10])])
    np.testing.assert_allclose(xyz(m["trail", 0].points), expected, atol=1e-12)
    for row in q[10:]:
        m = by_ns(builder.build(arm_pose(PARAMS, row), Time()))
    np.testing.assert_allclose(xyz(m["trail", 0].points), tool_position(PARAMS, q[-25:]), atol=1e-12)
    np.testing.assert_allclose([c.a for c in m["trail", 0].colors], trail_alpha(25), atol=1e-7)
    path = xyz(m["plan", 0].points)
    assert m["plan", 0].type == Marker.LINE_STRIP and len(path) == 100
    np.testing.assert_allclose(path[[0, -1]], tool_position(PARAMS, plan[[0, -1]]), atol=1e-12)
    goal = m["goal", 0].pose.position
    np.testing.assert_allclose([goal.x, goal.y, goal.z], tool_position(PARAMS, plan[-1]), atol=1e-12)
    builder.set_plan(np.zeros((0, 3)))                    # an empty trajectory removes the plan
    assert ("plan", 0) not in by_ns(builder.build(arm_pose(PARAMS, q[-1]), Time()))


def test_serialized_frames_are_the_built_messages():
    """The template path (what the node publishes) against rclpy's own serialization of the
    message ``build`` makes, frame by frame, through the plan and goal changes and a removed
    plan: the same message once deserialized (the padding bytes of CDR are not defined)."""
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray

    q = random_q(60, seed=5)
    plan = random_q(200, seed=6)
    built, wired = MarkerBuilder(reach(PARAMS), 12), MarkerBuilder(reach(PARAMS), 12)
    for k, row in enumerate(q):
        for b in (built, wired):
            if k == 5:
                b.set_plan(tool_path(PARAMS, plan, 50))
            if k == 20:
                b.set_goal(tool_position(PARAMS, plan[-1]))
            if k == 40:
                b.set_plan(np.zeros((0, 3)))
        stamp = Time(sec=k + 1, nanosec=1000 * k + 7)
        expected = deserialize_message(serialize_message(built.build(arm_pose(PARAMS, row), stamp)), MarkerArray)
        got = deserialize_message(wired.serialized(arm_pose(PARAMS, row), stamp), MarkerArray)
        assert got == expected, f"frame {k}"
        if k in (0, 30, 59):
            check_against_kinematics(got, row)
    assert [m.ns for m in got.markers][-2:] == ["trail", "goal"]


def test_wire_template_refuses_what_it_cannot_find_and_wrong_sizes():
    from std_msgs.msg import ColorRGBA

    from cea_arm_bringup.wire_template import WireTemplate

    colour = ColorRGBA(r=0.5)
    template = WireTemplate(colour, {"rgba": ("float32", [(colour, "r"), (colour, "g")])})
    template.fill("rgba", [0.25, 0.75])
    with pytest.raises(ValueError, match=r"slot rgba: expected 2 values, got 3"):
        template.fill("rgba", [0.25, 0.75, 1.0])
    assert colour.r == 0.5 and colour.g == 0.0                 # the message is left as it was
    # The same field twice: its sentinel is overwritten, so one of them is never found.
    with pytest.raises(ValueError, match=r"ColorRGBA: some slot fields are not found once"):
        WireTemplate(colour, {"a": ("float32", [(colour, "r")]), "b": ("float32", [(colour, "r")])})


# ---------------------------------------------------------------- the node as a process

def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _installed_urdf_text() -> str:
    from cea_arm_bringup.arm_markers import installed_urdf

    return installed_urdf().read_text()


def _description_qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _start_moving_arm(processes, ros_node, q0):
    """sim (lockstep, from q0) and the G(q) responder with an offset, so the arm moves."""
    from sensor_msgs.msg import JointState

    states = {}

    def on_state(msg):
        states.setdefault(_stamp_ns(msg.header.stamp), np.array(msg.position))

    ros_node.node.create_subscription(JointState, "joint_states", on_state, 10000)
    init = "initial_positions:=[" + ",".join(repr(float(v)) for v in q0) + "]"
    processes.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep", "-p", init])
    # The lockstep sim sends its first state once an effort_commands writer matched: the responder first.
    offset = "effort_offset:=[20.0, -20.0, 10.0, 5.0, -5.0, 2.0]"
    processes.start_command([sys.executable, "-m", "cea_arm_control.gravity_responder", "--ros-args", "-p", offset],
                            name="responder")
    # Any state: state 0 goes out once, and a reader still matching then (volatile) misses it.
    assert ros_node.spin_until(lambda: len(states) > 0, 60.0), "no state came from the simulator"
    return states


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_node_markers_equal_forward_kinematics_of_the_states(processes, ros_node):
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from visualization_msgs.msg import MarkerArray

    q0 = PARAMS.q_mid + np.random.default_rng(3).uniform(-0.3, 0.3, 6)
    states = _start_moving_arm(processes, ros_node, q0)
    frames = []
    ros_node.node.create_subscription(MarkerArray, "arm_markers", frames.append, 100)
    node = processes.start("cea_arm_bringup", "arm_markers", ["--ros-args", "-p", "rate:=20.0"])

    # A joint goal and a plan: the goal sphere at FK of the goal, the plan at FK of its points.
    goal_pub = ros_node.node.create_publisher(JointTrajectoryPoint, "joint_goal", 10)
    plan_pub = ros_node.node.create_publisher(JointTrajectory, "planned_trajectory", qos.PLANNED_TRAJECTORY_WRITER)
    assert ros_node.spin_until(lambda: len(frames) >= 3, 120.0), "no arm_markers\n" + node.log_text()
    goal = PARAMS.q_mid
    plan = random_q(30, seed=4)
    ros_node.spin_until(lambda: goal_pub.get_subscription_count() > 0 and plan_pub.get_subscription_count() > 0, 30.0)
    goal_pub.publish(JointTrajectoryPoint(positions=goal.tolist()))
    traj = JointTrajectory(joint_names=NAMES[::-1])      # another joint order: the node reorders by name
    for k, row in enumerate(plan):
        point = JointTrajectoryPoint(positions=row[::-1].tolist())
        point.time_from_start.nanosec = (k + 1) * 10 * MS
        traj.points.append(point)
    plan_pub.publish(traj)
    n_before = len(frames)
    assert ros_node.spin_until(lambda: len(frames) >= n_before + 15 and ("plan", 0) in by_ns(frames[-1])
                               and ("goal", 0) in by_ns(frames[-1]), 120.0), node.log_text()

    # Every frame whose state the probe heard (a reader starved of CPU can miss some of the
    # 1 kHz states: the simulator's writer keeps 10): the markers where forward kinematics of
    # the state of its stamp puts them.
    frames = list(frames)
    # The states the probe has queued behind the last frames (a starved probe lags the node).
    newest = max(_stamp_ns(a.markers[0].header.stamp) for a in frames)
    assert ros_node.spin_until(lambda: max(states) >= newest, 60.0), \
        f"the probe's joint_states stop at {max(states)} ns, before the newest frame's {newest} ns"
    stamps = []
    for array in frames:
        t = _stamp_ns(array.markers[0].header.stamp)
        assert all(_stamp_ns(m.header.stamp) == t for m in array.markers)
        assert t % MS == 0 and t <= max(states), f"frame stamped {t} ns: no such joint_states stamp"
        stamps.append(t)
        if t in states:
            check_against_kinematics(array, states[t])
    checked = [t for t in stamps if t in states]
    assert len(checked) >= 15, f"only {len(checked)} of {len(stamps)} frames have their state in the probe"
    assert len(set(stamps)) == len(stamps)                                  # one frame per new state
    moved = np.abs(states[checked[-1]] - states[checked[0]]).max()
    assert moved > 1e-2, f"the arm moved only {moved} rad: the test compares a still arm"
    last = by_ns(frames[-1])
    goal_xyz = last["goal", 0].pose.position
    np.testing.assert_allclose([goal_xyz.x, goal_xyz.y, goal_xyz.z], tool_position(PARAMS, goal), atol=1e-9)
    np.testing.assert_allclose(xyz(last["plan", 0].points), tool_position(PARAMS, plan), atol=1e-9)
    trail = xyz(last["trail", 0].points)
    assert len(trail) >= 2
    if stamps[-1] in states:
        np.testing.assert_allclose(trail[-1], tool_position(PARAMS, states[stamps[-1]]), atol=1e-9)

    # robot_description: a subscriber created now (late) still gets the URDF.
    descriptions = []
    ros_node.node.create_subscription(String, "robot_description", descriptions.append, _description_qos())
    assert ros_node.spin_until(lambda: descriptions, 30.0), "a late subscriber got no robot_description"
    assert descriptions[0].data == _installed_urdf_text()
    assert node.running


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_recorder_records_markers_and_the_latched_description(processes, ros_node, tmp_path):
    from cea_arm_bag import BagReader

    states = _start_moving_arm(processes, ros_node, PARAMS.q_mid)
    node = processes.start("cea_arm_bringup", "arm_markers", [])
    assert ros_node.spin_until(lambda: ros_node.node.count_publishers("/robot_description") > 0
                               and len(states) > 100, 120.0), node.log_text()
    time.sleep(1.0)                       # the description was published long before the recorder starts
    out = tmp_path / "view.mcap"
    statuses = diagnostics_of(ros_node, "/cea_arm_recorder: recording")
    recorder = processes.start("cea_arm_bag", "recorder", ["--ros-args", "-p", f"output:={out}",
                                                           "-p", "diagnostics.period:=0.2"])

    def recorded_enough() -> bool:
        """The recorder's own counts: 30 frames (1 s at 30 Hz) of /arm_markers and /tf, the two latched topics."""
        if not statuses:
            return False
        values = status_values(statuses[-1])
        count = lambda topic: int(values.get(f"messages.{topic}", 0))  # noqa: E731
        return (min(count("/arm_markers"), count("/tf")) >= 30 and count("/joint_states") > 100
                and count("/robot_description") == 1 and count("/tf_static") == 1)

    assert ros_node.spin_until(recorded_enough, 60.0), (statuses[-1:], recorder.log_text()[-2000:])
    assert processes.stop(recorder, timeout=20.0) == 0, recorder.log_text()
    with BagReader(out) as bag:
        assert bag.topics["/robot_description"].message_count == 1
        assert "durability: transient_local" in bag.topics["/robot_description"].metadata["offered_qos_profiles"]
        assert bag.topics["/arm_markers"].message_count > 0
        (_, description), = list(bag.deserialized("/robot_description"))
        assert description.data == _installed_urdf_text()
        # The recorded frames against forward kinematics of the recorded states of their stamps.
        recorded = {_stamp_ns(m.header.stamp): np.array(m.position)[[list(m.name).index(j) for j in NAMES]]
                    for _, m in bag.deserialized("/joint_states")}
        arrays = [m for _, m in bag.deserialized("/arm_markers")]
        assert bag.topics["/tf_static"].message_count == 1
        assert "durability: transient_local" in bag.topics["/tf_static"].metadata["offered_qos_profiles"]
        (_, static), = list(bag.deserialized("/tf_static"))
        dynamic = [m for _, m in bag.deserialized("/tf")]
    check_transforms_against_kinematics(static, dynamic, recorded)
    # (Frames from before the recorder's joint_states subscription matched have no recorded state.)
    arrays = [a for a in arrays if _stamp_ns(a.markers[0].header.stamp) >= min(recorded)]
    matched = [a for a in arrays if _stamp_ns(a.markers[0].header.stamp) in recorded]
    assert len(matched) >= 0.9 * len(arrays) and len(matched) >= 10, \
        f"{len(matched)} of {len(arrays)} frames have their state in the bag"
    for array in matched:
        check_against_kinematics(array, recorded[_stamp_ns(array.markers[0].header.stamp)])


def _pose(transform) -> np.ndarray:
    """A geometry_msgs/Transform as (4, 4), the rotation rebuilt from the quaternion."""
    from cea_arm_model.kinematics import axis_angle_to_rotation

    r, t = transform.rotation, transform.translation
    quaternion = np.array([r.x, r.y, r.z, r.w])
    assert abs(np.linalg.norm(quaternion) - 1.0) < 1e-12
    half = math.atan2(np.linalg.norm(quaternion[:3]), quaternion[3])
    pose = np.eye(4)
    if half > 0.0:
        pose[:3, :3] = axis_angle_to_rotation(quaternion[:3], 2.0 * half)
    pose[:3, 3] = [t.x, t.y, t.z]
    return pose


def check_transforms_against_kinematics(static, dynamic, states) -> None:
    """The recorded /tf_static and /tf, composed from base_link, put link1..link6 and tool0 where
    the MDH forward kinematics of the recorded state of each /tf message's stamp puts R_1..R_6, R_E."""
    fixed = {t.child_frame_id: (t.header.frame_id, _pose(t.transform)) for t in static.transforms}
    assert set(fixed) == {"base", "tool0"} and fixed["base"][0] == "base_link" and fixed["tool0"][0] == "link6"
    np.testing.assert_allclose(fixed["base"][1], np.eye(4), atol=1e-15)
    checked = 0
    for message in dynamic:
        stamps = {_stamp_ns(t.header.stamp) for t in message.transforms}
        assert len(stamps) == 1 and len(message.transforms) == 6
        stamp = stamps.pop()
        if stamp not in states:
            continue
        edges = dict(fixed, **{t.child_frame_id: (t.header.frame_id, _pose(t.transform)) for t in message.transforms})
        frames = link_frames(PARAMS, states[stamp])
        for i, link in enumerate([f"link{k}" for k in range(1, 7)] + ["tool0"]):
            pose, frame = np.eye(4), link
            while frame != "base_link":
                parent, edge = edges[frame]
                pose, frame = edge @ pose, parent
            np.testing.assert_allclose(pose, frames[i], atol=1e-9, err_msg=f"{link} at {stamp} ns")
        checked += 1
    assert checked >= 10, f"only {checked} of {len(dynamic)} /tf messages have their state in the bag"


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize("arg, reason", [
    ("rate:=0.0", "rate: must be > 0, got 0.0"),
    ("trail_length:=1", "trail_length: must be >= 2, got 1"),
    ("urdf:=/nonexistent/cea_arm.urdf", "urdf: no URDF file at /nonexistent/cea_arm.urdf"),
    ("rate:=fast", "rate"),                              # a string for a double parameter
])
def test_bad_start_up_parameter_is_one_line_and_exit_1(processes, arg, reason):
    proc = processes.start("cea_arm_bringup", "arm_markers", ["--ros-args", "-p", arg])
    assert proc.popen.wait(timeout=60) == 1, proc.log_text()
    lines = [x for x in proc.log_text().splitlines() if x.strip()]
    assert len(lines) == 1 and reason in lines[0], proc.log_text()
    assert "Traceback" not in proc.log_text()


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_no_robot_description_where_robot_state_publisher_publishes_it(processes, ros_node):
    node = processes.start("cea_arm_bringup", "arm_markers", ["--ros-args", "-p", "publish_robot_description:=false",
                                                              "-p", "publish_tf:=false"])
    assert ros_node.spin_until(lambda: ros_node.node.count_publishers("/arm_markers") > 0, 60.0), node.log_text()
    ros_node.spin(1.0)
    assert ros_node.node.count_publishers("/robot_description") == 0
    assert ros_node.node.count_publishers("/tf") == 0 and ros_node.node.count_publishers("/tf_static") == 0
    assert "robot_description not published here" in node.log_text() and node.running


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_diagnostics_frames_states_and_the_frame_rate_threshold(processes, ros_node):
    """/diagnostics: frames, states, frame rate against ``rate``, state age, robot_description; the frame-rate
    threshold judges only while states keep coming: refused states (no frames) WARN at the default, no
    states at all is OK, a warn fraction set above 1 at run time WARNs while good states come."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.parameter_client import AsyncParameterClient
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Header

    statuses = []
    ros_node.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: statuses.extend(
        s for s in m.status if s.name == "/cea_arm_markers: markers"), 100)
    feed = {"names": NAMES, "on": True, "k": 0}
    pub = ros_node.node.create_publisher(JointState, "joint_states", 10)

    def publish_state():
        if feed["on"]:
            feed["k"] += 1
            pub.publish(JointState(header=Header(stamp=Time(sec=feed["k"])), name=feed["names"],
                                   position=[float(v) for v in PARAMS.q_mid]))

    ros_node.node.create_timer(0.005, publish_state)       # 200 Hz, well above rate
    node = processes.start("cea_arm_bringup", "arm_markers", ["--ros-args", "-p", "rate:=10.0",
                                                              "-p", "diagnostics.period:=0.5"])

    def next_status(pred, timeout=60.0):
        start = len(statuses)
        assert ros_node.spin_until(lambda: any(pred(s) for s in statuses[start:]), timeout), \
            [status_values(s) for s in statuses[-2:]] + [node.log_text()]
        return [s for s in statuses[start:] if pred(s)][-1]

    def judged(s):
        return status_values(s)["states_keep_coming"] == "true"

    s = next_status(lambda s: judged(s) and int(status_values(s)["frames_published"]) > 0)
    v = status_values(s)
    assert v["rate"] == "10" and v["robot_description"] == "true" and v["states_ignored"] == "0"
    assert 0 < int(v["frames_published"]) <= int(v["states_seen"])
    assert float(v["frame_rate_fraction"]) == pytest.approx(float(v["frame_rate"]) / 10.0, rel=1e-4)
    assert 0.0 <= float(v["newest_state_age"]) < 0.5 + 5 * 0.1     # a period, with slack for a loaded machine
    assert (s.level == DiagnosticStatus.WARN) == (float(v["frame_rate_fraction"]) <= 0.5), s.message

    feed["names"] = [f"x{i}" for i in range(6)]                 # refused: states come, frames stop
    s = next_status(lambda s: judged(s) and status_values(s)["frame_rate"] == "0")
    assert s.level == DiagnosticStatus.WARN and s.message.startswith("frame_rate_fraction 0 "), s.message
    assert int(status_values(s)["states_ignored"]) > 0

    feed["on"] = False                                           # no states: not judged
    s = next_status(lambda s: not judged(s) and status_values(s)["frame_rate"] == "0")
    assert s.level == DiagnosticStatus.OK, s.message

    client = AsyncParameterClient(ros_node.node, "cea_arm_markers")
    assert ros_node.spin_until(client.services_are_ready, 60.0), "no parameter services"
    assert ros_node.set_parameter(client, "diagnostics.frame_rate_fraction.warn", 5.0).successful
    feed["names"], feed["on"] = NAMES, True
    s = next_status(lambda s: judged(s) and int(status_values(s)["frames_published"]) > 0
                    and float(status_values(s)["frame_rate"]) > 0)
    assert s.level == DiagnosticStatus.WARN and s.message.startswith("frame_rate_fraction"), s.message
    assert "<= WARN 5" in s.message and node.running
