"""Helpers for the bag tests: write small synthetic runs with BagWriter, run the CLI."""

from __future__ import annotations

import subprocess

import numpy as np

from cea_arm_bag import BagWriter, offered_qos_yaml
from cea_arm_ros.processes import resolve_executable

JOINTS = [f"joint{k}" for k in range(1, 7)]


def reliable_qos_yaml() -> str:
    from cea_arm_ros import qos

    return offered_qos_yaml([qos.JOINT_STATES])


def joint_state_bytes(stamp_ns: int, q, qd, tau) -> bytes:
    from rclpy.serialization import serialize_message

    from cea_arm_ros.messages import joint_state_message

    return serialize_message(joint_state_message(int(stamp_ns), q, qd, tau, JOINTS))


def write_run(path, n: int = 500, *, error_joint: int | None = None, error: float = 0.0,
              skip: tuple = (), seed: int = 0) -> int:
    """A synthetic 1 kHz run (joint_states, tracking_error, effort_commands, /clock); returns n."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from cea_arm_ros.messages import time_from_ns

    rng = np.random.default_rng(seed)
    t0 = 1_000_000_000
    with BagWriter(path) as bag:
        qos = reliable_qos_yaml()
        ids = {name: bag.add_topic(f"/{name}", "sensor_msgs/msg/JointState", offered_qos_yaml=qos)
               for name in ("joint_states", "tracking_error", "effort_commands")}
        clock = bag.add_topic("/clock", "rosgraph_msgs/msg/Clock", offered_qos_yaml=qos)
        q_mid = np.array([-1.5, 0.0, -1.5, -1.5, 0.0, -1.5])
        for i in range(n):
            if i in skip:
                continue
            stamp = t0 + i * 1_000_000
            q = q_mid + 0.1 * np.sin(1e-3 * i + np.arange(6))
            e = rng.uniform(-0.01, 0.01, 6)
            if error_joint is not None and i == n // 2:
                e[error_joint] = error
            tau = rng.uniform(-100, 100, 6)
            c = Clock(clock=time_from_ns(stamp))
            bag.write(clock, serialize_message(c), stamp, stamp)
            bag.write(ids["joint_states"], joint_state_bytes(stamp, q, np.zeros(6), tau), stamp, stamp)
            bag.write(ids["tracking_error"], joint_state_bytes(stamp, e, e, np.zeros(6)), stamp, stamp)
            bag.write(ids["effort_commands"], joint_state_bytes(stamp, np.zeros(6), np.zeros(6), tau), stamp, stamp)
    return n


def run_bag(*args, timeout: float = 60) -> subprocess.CompletedProcess:
    """``bag ARGS...`` as installed (``ros2 run cea_arm_bag bag``)."""
    exe = resolve_executable("cea_arm_bag", "bag")
    return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True, timeout=timeout)
