"""The interface packages PyPI lacks (control_msgs, tf2_msgs), as ``scripts/build_interfaces.py``
builds them on the PyPI set-up (a ROS install provides them instead).

What a peer from a real Jazzy install checks is the type hash (RIHS01) each endpoint
announces on the wire, so the hashes are read from the ROS graph, and compared with those of
real Jazzy builds of the packages (ros-jazzy-control-msgs 5.x, ros-jazzy-tf2-msgs). A bag's
schema for the types is rosbag2's concatenation of the installed definitions, and an
independent reader (rosbags) computes the same hashes from it.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

#: RIHS01 type hashes of real ROS 2 Jazzy builds of the packages.
JAZZY_HASHES = {
    "tf2_msgs/msg/TFMessage": "e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    "control_msgs/action/FollowJointTrajectory": "738ebcb7a2d7cfa42f9f1001cc99ce3a4383d1cfe508015d9be8485e4b1c66f6",
    "control_msgs/action/FollowJointTrajectory_Goal":
        "8a9060704b269608f5a340934cc26e66869dd14bdac29e2e7fd9ec8b9882d205",
    "control_msgs/action/FollowJointTrajectory_FeedbackMessage":
        "80398fcb9674a79081a9906e2ccf0c804dd7cb15e22e362e606ee87186beab71",
    "control_msgs/msg/JointTolerance": "c254f9cece0f3b733017b6990fd46d1326e25242d6b8844398c97d9a88e7d648",
}
SEP = "=" * 80 + "\n"


def share(package: str) -> Path:
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(package))


def wire_hash(node, topic: str, timeout: float = 5.0) -> str:
    """The type hash the graph announces for ``topic``'s publisher."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        infos = node.node.get_publishers_info_by_topic(topic)
        if infos:
            return str(infos[0].topic_type_hash)
        time.sleep(0.02)
    raise AssertionError(f"no publisher of {topic} in the graph within {timeout} s")


def test_type_hashes_on_the_wire_are_jazzy_s(ros_node):
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTolerance
    from rclpy.action import ActionServer
    from tf2_msgs.msg import TFMessage

    node = ros_node.node
    node.create_publisher(TFMessage, "/tf", 10)
    node.create_publisher(JointTolerance, "tolerance_probe", 10)
    server = ActionServer(node, FollowJointTrajectory, "follow_joint_trajectory", lambda handle: None)
    try:
        seen = {
            "tf2_msgs/msg/TFMessage": wire_hash(ros_node, "/tf"),
            "control_msgs/msg/JointTolerance": wire_hash(ros_node, "tolerance_probe"),
            "control_msgs/action/FollowJointTrajectory_FeedbackMessage":
                wire_hash(ros_node, "follow_joint_trajectory/_action/feedback"),
        }
    finally:
        server.destroy()
    assert seen == {name: f"RIHS01_{JAZZY_HASHES[name]}" for name in seen}


def test_action_and_goal_type_descriptions_are_jazzy_s():
    """The action's own hash and its goal's are in no endpoint's announcement: they come from
    the type description the generator wrote and compiled into the libraries."""
    description = json.loads((share("control_msgs") / "action" / "FollowJointTrajectory.json").read_text())
    hashes = {entry["type_name"]: entry["hash_string"] for entry in description["type_hashes"]}
    for name in ("control_msgs/action/FollowJointTrajectory", "control_msgs/action/FollowJointTrajectory_Goal"):
        assert hashes[name] == f"RIHS01_{JAZZY_HASHES[name]}", name


def test_messages_round_trip_through_cdr():
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTrajectoryControllerState
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from tf2_msgs.msg import TFMessage

    tf = TFMessage(transforms=[TransformStamped(child_frame_id="link1")])
    tf.transforms[0].transform.rotation.w = 1.0
    state = JointTrajectoryControllerState(joint_names=["joint1"], speed_scaling_factor=1.0)
    state.output.effort = [12.5]
    goal = FollowJointTrajectory.Goal()
    goal.goal_time_tolerance.nanosec = 5
    for message in (tf, state, goal):
        assert deserialize_message(serialize_message(message), type(message)) == message
    assert FollowJointTrajectory.Result.PATH_TOLERANCE_VIOLATED == -4


def test_bag_schemas_are_rosbag2_s_and_read_back_independently(tmp_path):
    from rclpy.serialization import serialize_message
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from tf2_msgs.msg import TFMessage
    from geometry_msgs.msg import TransformStamped

    from cea_arm_bag import BagWriter, full_message_definition

    def msg(pkg, name):
        return (share(pkg) / "msg" / f"{name}.msg").read_text()

    # rosbag2's concatenation, built by hand: the root, then each dependency once, depth first,
    # a file's dependencies in sorted order (TransformStamped: geometry_msgs/Transform before
    # std_msgs/Header; Transform: Quaternion before Vector3).
    encoding, text = full_message_definition("tf2_msgs/msg/TFMessage")
    expected = msg("tf2_msgs", "TFMessage")
    for dep, name in (("geometry_msgs", "TransformStamped"), ("geometry_msgs", "Transform"),
                      ("geometry_msgs", "Quaternion"), ("geometry_msgs", "Vector3"),
                      ("std_msgs", "Header"), ("builtin_interfaces", "Time")):
        expected += "\n" + SEP + f"MSG: {dep}/{name}\n" + msg(dep, name)
    assert (encoding, text) == ("ros2msg", expected)

    # rosbags parses every part and hashes the result as rosbag2 users' tools would.
    store = get_typestore(Stores.EMPTY)
    for type_name in ("tf2_msgs/msg/TFMessage", "control_msgs/msg/JointTolerance"):
        _, text = full_message_definition(type_name)
        parts = text.split("\n" + SEP)
        types = get_types_from_msg(parts[0], type_name)
        for part in parts[1:]:
            head, body = part.split("\n", 1)
            pkg, name = head.removeprefix("MSG: ").split("/")
            types.update(get_types_from_msg(body, f"{pkg}/msg/{name}"))
        store.register(types)
        assert store.hash_rihs01(type_name) == f"RIHS01_{JAZZY_HASHES[type_name]}", type_name

    message = TFMessage(transforms=[TransformStamped(child_frame_id="link6")])
    message.transforms[0].transform.translation.x = 0.25
    with BagWriter(tmp_path / "tf.mcap") as bag:
        channel = bag.add_topic("/tf", "tf2_msgs/msg/TFMessage",
                                type_hash=f"RIHS01_{JAZZY_HASHES['tf2_msgs/msg/TFMessage']}")
        bag.write(channel, serialize_message(message), 1000, 1000)
    with AnyReader([tmp_path / "tf.mcap"]) as reader:
        (connection, _, raw), = list(reader.messages())
        back = reader.deserialize(raw, connection.msgtype)
    assert connection.msgtype == "tf2_msgs/msg/TFMessage"
    assert back.transforms[0].child_frame_id == "link6" and back.transforms[0].transform.translation.x == 0.25


def test_build_is_a_no_op_when_nothing_changed(tmp_path):
    """The set-up runs the builder every time: with the stamp current it must not rebuild."""
    import subprocess
    import sys

    repo = Path(__file__).resolve().parents[2]
    prefix = repo / "install" / "interfaces"
    if not (prefix / ".cea_arm_interfaces").exists():
        pytest.skip("the interface packages come from the ROS install here, not from scripts/build_interfaces.py")
    done = subprocess.run([sys.executable, str(repo / "scripts" / "build_interfaces.py"), str(prefix),
                           str(repo / "build" / "interfaces")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "up to date" in done.stdout, done.stdout
