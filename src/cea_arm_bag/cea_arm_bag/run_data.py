"""A recorded arm run as arrays: joint states, tracking error and effort commands from one bag.

Times are the messages' ``header.stamp`` [s] (ROS time, simulated under use_sim_time); joint
columns follow ``joint1``..``joint6`` whatever order a message lists its names in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import BagError
from .reader import BagReader

STREAMS = ("joint_states", "tracking_error", "effort_commands")


@dataclass
class JointStream:
    """One JointState topic: ``t`` (N,) [s], ``position``/``velocity``/``effort`` (N, n_joints)."""

    topic: str
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def stream_topic(bag: BagReader, name: str, namespace: str = "/") -> str | None:
    """The bag's topic ``<namespace>/<name>`` (None when absent)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    topic = f"{ns}/{name}"
    return topic if topic in bag.topics else None


def _column(values, order, n_msg_fields: int) -> np.ndarray:
    if len(values) == 0:
        return np.full(len(order), np.nan)
    arr = np.asarray(values, dtype=float)
    if len(arr) != n_msg_fields:
        raise BagError(f"a message has {len(arr)} values for {n_msg_fields} joint names")
    return arr[order]


def load_joint_stream(bag: BagReader, topic: str, joint_names) -> JointStream:
    """Every JointState of ``topic`` as arrays over ``joint_names``."""
    if bag.topics[topic].type_name != "sensor_msgs/msg/JointState":
        raise BagError(f"{topic}: expected sensor_msgs/msg/JointState, got {bag.topics[topic].type_name}")
    t, q, qd, tau = [], [], [], []
    for _log, msg in bag.deserialized(topic):
        names = list(msg.name)
        try:
            order = [names.index(j) for j in joint_names]
        except ValueError as err:
            raise BagError(f"{topic}: a message lacks joint names {list(joint_names)} (has {names})") from err
        t.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        q.append(_column(msg.position, order, len(names)))
        qd.append(_column(msg.velocity, order, len(names)))
        tau.append(_column(msg.effort, order, len(names)))
    n = len(joint_names)
    shape = (len(t), n)
    return JointStream(topic, np.asarray(t), np.reshape(q, shape), np.reshape(qd, shape), np.reshape(tau, shape))


def load_run(bag: BagReader, joint_names, namespace: str = "/") -> dict[str, JointStream]:
    """The run's joint streams present in the bag, keyed by stream name (see STREAMS)."""
    out = {}
    for name in STREAMS:
        topic = stream_topic(bag, name, namespace)
        if topic is not None:
            out[name] = load_joint_stream(bag, topic, joint_names)
    return out
