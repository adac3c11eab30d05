"""A recorded arm run as arrays: joint states, tracking error and effort commands from one bag,
which of its topics holds the plans (``plan_topic``) and the plans themselves (``load_plans``).

Times are the messages' ``header.stamp`` [s] (ROS time, simulated under use_sim_time); joint
columns follow ``joint1``..``joint6`` whatever order a message lists its names in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cea_arm_model.joints import JointOrderError, reorder
from cea_arm_ros.messages import JointStateDecoder, ns_to_seconds, to_seconds

from .errors import BagError
from .reader import BagReader

STREAMS = ("joint_states", "tracking_error", "effort_commands")
#: Where a bag holds the plans, newest first: ``planned_trajectory`` (the planner's copy of each
#: plan the controller took, whatever its command interface) or, in bags recorded before it
#: existed, ``joint_trajectory`` (the plans as the planner sent them on the topic).
PLAN_TOPICS = ("planned_trajectory", "joint_trajectory")


@dataclass
class JointStream:
    """One JointState topic: ``t`` (N,) [s], ``position``/``velocity``/``effort`` (N, n_joints)."""

    topic: str
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass
class RecordedMotion:
    """One recorded plan (``plan_topic``): the time the recorder received it [s] (the motion's
    start, on the bag's clock), point times [s] (K,) and positions (K, n_joints)."""

    t_receive: float
    times: np.ndarray
    positions: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0


def stamps_ns(t) -> np.ndarray:
    """Stamps [s] (a JointStream's ``t``, floats) back to the recorded integer nanoseconds."""
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


def stream_topic(bag: BagReader, name: str, namespace: str = "/") -> str | None:
    """The bag's topic ``<namespace>/<name>`` (None when absent)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    topic = f"{ns}/{name}"
    return topic if topic in bag.topics else None


def plan_topic(bag: BagReader, namespace: str = "/") -> str | None:
    """The bag's topic of plans under ``namespace``: the first of PLAN_TOPICS it has (None when neither)."""
    for name in PLAN_TOPICS:
        topic = stream_topic(bag, name, namespace)
        if topic is not None:
            return topic
    return None


def load_joint_stream(bag: BagReader, topic: str, joint_names) -> JointStream:
    """Every JointState of ``topic`` as arrays over ``joint_names`` (an empty field gives NaN).

    Raises BagError naming the topic when a message's names cannot be put in that order
    (``cea_arm_model.joints`` vocabulary).
    """
    if bag.topics[topic].type_name != "sensor_msgs/msg/JointState":
        raise BagError(f"{topic}: expected sensor_msgs/msg/JointState, got {bag.topics[topic].type_name}")
    decoder = JointStateDecoder(joint_names)
    t, rows = [], []
    for _log, msg in bag.deserialized(topic):
        try:
            rows.append(decoder.arrays(msg, ("position", "velocity", "effort"), empty_as_nan=True))
        except JointOrderError as err:
            raise BagError(f"{topic}: a message at {to_seconds(msg.header.stamp):.9f} s: {err}") from err
        t.append(to_seconds(msg.header.stamp))
    values = np.reshape(rows, (len(t), 3, len(joint_names)))
    return JointStream(topic, np.asarray(t), values[:, 0], values[:, 1], values[:, 2])


def load_run(bag: BagReader, joint_names, namespace: str = "/") -> dict[str, JointStream]:
    """The run's joint streams present in the bag, keyed by stream name (see STREAMS)."""
    out = {}
    for name in STREAMS:
        topic = stream_topic(bag, name, namespace)
        if topic is not None:
            out[name] = load_joint_stream(bag, topic, joint_names)
    return out


def load_plans(bag: BagReader, joint_names, namespace: str = "/") -> list[RecordedMotion]:
    """Every plan of the bag (``plan_topic``; none without it), in receive order, positions over
    ``joint_names``. Raises BagError naming the topic for a plan without those joints or with
    ragged points."""
    topic = plan_topic(bag, namespace)
    plans = []
    if topic is None:
        return plans
    for log_ns, msg in bag.deserialized(topic):
        times = np.array([to_seconds(p.time_from_start) for p in msg.points])
        try:
            given = np.array([p.positions for p in msg.points], dtype=float)
            positions = reorder(msg.joint_names, given.reshape(len(msg.points), len(msg.joint_names)),
                                joint_names, "positions")
        except ValueError as err:  # JointOrderError, or ragged points
            raise BagError(f"unusable plan on {topic} ({err})") from err
        plans.append(RecordedMotion(ns_to_seconds(log_ns), times, positions))
    return sorted(plans, key=lambda plan: plan.t_receive)

