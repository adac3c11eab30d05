"""Passive subscriptions (cea_arm_ros.polled): never run by the executor, taken in order when asked."""

from __future__ import annotations

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from cea_arm_ros.polled import passive_subscription, take_all, take_newest

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def _publish_matched(ros_node, pub, texts):
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, 10.0), "not matched"
    for text in texts:
        pub.publish(String(data=text))


def test_spinning_never_runs_the_callback_and_take_all_keeps_order_and_info(ros_node):
    node = ros_node.node
    sub = passive_subscription(node, String, "passive_test", QOS)
    pub = node.create_publisher(String, "passive_test", QOS)
    texts = [f"m{i}" for i in range(20)]
    _publish_matched(ros_node, pub, texts)
    ros_node.spin(0.5)  # a callback would raise RuntimeError here
    taken = take_all(sub)
    assert [msg.data for msg, _ in taken] == texts
    received = [info["received_timestamp"] for _, info in taken]
    assert all(r > 0 for r in received) and received == sorted(received)
    assert [info["publication_sequence_number"] for _, info in taken] == list(range(1, 21))
    assert take_all(sub) == []


def test_take_all_limit_and_take_newest_raw(ros_node):
    from rclpy.serialization import deserialize_message

    node = ros_node.node
    sub = passive_subscription(node, String, "passive_raw", QOS, raw=True)
    pub = node.create_publisher(String, "passive_raw", QOS)
    _publish_matched(ros_node, pub, ["a", "b", "c", "d"])
    ros_node.spin(0.3)
    first = take_all(sub, limit=1)
    assert len(first) == 1 and isinstance(first[0][0], bytes)
    assert deserialize_message(first[0][0], String).data == "a"
    assert deserialize_message(take_newest(sub), String).data == "d"
    assert take_newest(sub) is None


def test_the_callback_raises_if_an_executor_ever_runs_it(ros_node):
    sub = passive_subscription(ros_node.node, String, "passive_guard", QOS)
    with pytest.raises(RuntimeError, match="passive subscription"):
        sub.callback(String())


def test_detached_subscription_under_the_events_executor_and_serialized_taker(ros_node):
    """The EventsExecutor runs every subscription of a node (no callback groups): a detached one
    is never run; SerializedTaker takes its messages as the same CDR bytes rclpy takes, in order,
    with the publisher's source timestamp, then None."""
    import numpy as np
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import deserialize_message

    from cea_arm_ros.polled import SerializedTaker, detached_subscription

    node = ros_node.node
    sub = detached_subscription(node, String, "detached_test", QOS, raw=True)
    reference = detached_subscription(node, String, "detached_test", QOS, raw=True)  # (a passive one would run)
    pub = node.create_publisher(String, "detached_test", QOS)
    texts = ["x" * n for n in (0, 1, 100, 200_000)]
    _publish_matched(ros_node, pub, texts)
    ros_node.executor.remove_node(node)
    events = EventsExecutor(context=ros_node.context)
    events.add_node(node)
    try:
        for _ in range(20):
            events.spin_once(timeout_sec=0.02)  # a callback of the detached subscription would raise
    finally:
        events.remove_node(node)
        events.shutdown()
        ros_node.executor.add_node(node)
    taker = SerializedTaker(sub)
    try:
        taken = [taker.take() for _ in texts]
        assert taker.take() is None
    finally:
        taker.close()
        sub.destroy()
    expected = take_all(reference)
    reference.destroy()
    assert [deserialize_message(bytes(data), String).data for data, _ in taken] == texts
    for (data, info), (raw, ref_info) in zip(taken, expected):
        assert isinstance(data, np.ndarray) and data.dtype == np.uint8
        assert bytes(data) == raw
        assert info["source_timestamp"] == ref_info["source_timestamp"] > 0


def _thread_niceness() -> dict:
    """{thread id: niceness} of this process's threads (Linux /proc)."""
    import os

    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except FileNotFoundError:  # ended meanwhile
            continue
        out[int(tid)] = int(fields[16])  # field 19 of stat; fields[0] is field 3
    return out


def test_side_subscription_has_its_own_low_priority_participant_and_the_owners_remapping(ros_node):
    """A SideSubscription's node is <owner>_<suffix> in the owner's namespace, subscribed to the
    owner's resolved (remapped) name; the threads it starts run at the niceness asked, the
    caller's stays; messages are taken from it; close() takes the node out of the graph."""
    import os
    import threading

    import rclpy
    from rclpy.serialization import deserialize_message

    from cea_arm_ros.polled import SerializedTaker, SideSubscription

    owner = rclpy.create_node("side_owner", context=ros_node.context, namespace="/armx",
                              cli_args=["--ros-args", "-r", "side_test:=side_remapped"])
    before = _thread_niceness()
    caller = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    side = SideSubscription(owner, String, "side_test", QOS, suffix="intake", niceness=19)
    try:
        started = {tid: nice for tid, nice in _thread_niceness().items() if tid not in before}
        assert started and set(started.values()) == {19}, started
        assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == caller
        assert side.node_name == "/armx/side_owner_intake" and "niceness 19" in side.report
        node = ros_node.node
        assert ros_node.spin_until(lambda: any(
            (i.node_namespace, i.node_name) == ("/armx", "side_owner_intake")
            for i in node.get_subscriptions_info_by_topic("/armx/side_remapped")), 10.0)
        pub = node.create_publisher(String, "/armx/side_remapped", QOS)
        _publish_matched(ros_node, pub, ["one", "two"])
        taker = SerializedTaker(side.subscription)
        try:
            taken = []
            ros_node.spin_until(lambda: taken.append(taker.take()) or len([t for t in taken if t]) == 2, 10.0)
        finally:
            taker.close()
        assert [deserialize_message(bytes(d), String).data for d, _ in filter(None, taken)] == ["one", "two"]
    finally:
        side.close()
        side.close()  # idempotent
        owner.destroy_node()
    assert ros_node.spin_until(lambda: ("side_owner_intake", "/armx") not in node.get_node_names_and_namespaces(),
                               10.0)
