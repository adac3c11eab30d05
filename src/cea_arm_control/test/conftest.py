"""Fixtures for the controller's process tests: a probe on the test's ROS node that
records the controller's topics, feeds it states and sends it trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from cea_arm_ros.messages import duration_from_seconds, time_from_ns, to_ns

CONTROLLER = ("cea_arm_control", "controller")
SIM = ("cea_arm_sim", "sim")


def make_trajectory(names, times, positions, velocities=None, accelerations=None, stamp_ns_=0):
    """A trajectory_msgs/JointTrajectory; times [s] (M,), per-point lists in ``names`` order."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.header.stamp = time_from_ns(stamp_ns_)
    msg.joint_names = list(names)
    for i, t in enumerate(times):
        p = JointTrajectoryPoint()
        p.positions = [float(v) for v in positions[i]]
        if velocities is not None:
            p.velocities = [float(v) for v in velocities[i]]
        if accelerations is not None:
            p.accelerations = [float(v) for v in accelerations[i]]
        p.time_from_start = duration_from_seconds(t)
        msg.points.append(p)
    return msg


def trajectory_cdr(names, times_ns, positions, velocities, accelerations, stamp_ns_=0) -> bytes:
    """A JointTrajectory serialized as CDR (little endian, XCDR1) by a plain struct writer,
    for trajectories too long to build as rclpy messages in a test; arrays (M, k).
    ``test_trajectory_cdr_matches_rclpy`` checks it against rclpy's deserialisation."""
    import struct

    out = bytearray(b"\x00\x01\x00\x00")

    def align(n):
        out.extend(b"\x00" * ((-(len(out) - 4)) % n))

    def u32(v, fmt="<I"):
        align(4)
        out.extend(struct.pack(fmt, v))

    def string(text):
        raw = text.encode() + b"\x00"
        u32(len(raw))
        out.extend(raw)

    u32(int(stamp_ns_ // 1_000_000_000), "<i")
    u32(int(stamp_ns_ % 1_000_000_000))
    string("")
    u32(len(names))
    for name in names:
        string(name)
    u32(len(times_ns))
    for i, t in enumerate(times_ns):
        for field in (positions, velocities, accelerations, None):
            values = () if field is None else field[i]
            u32(len(values))
            if len(values):
                align(8)
                out.extend(struct.pack(f"<{len(values)}d", *values))
        u32(int(t) // 1_000_000_000, "<i")
        u32(int(t) % 1_000_000_000)
    return bytes(out)


class ControllerProbe:
    """Records joint_states, effort_commands and tracking_error (stamp ns -> arrays)."""

    def __init__(self, test_node, *, feeder: bool = False):
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        from cea_arm_ros import qos

        self.tn = test_node
        node = test_node.node
        deep = 10000  # every message of a run, even when the test process is starved of CPU
        self.states: dict = {}
        self.commands: dict = {}
        self.errors: dict = {}
        self.command_names = None
        if not feeder:
            node.create_subscription(JointState, "joint_states", self._on_state, qos.with_depth(qos.JOINT_STATES, deep))
        node.create_subscription(JointState, "effort_commands", self._on_command,
                                 qos.with_depth(qos.EFFORT_COMMANDS, deep))
        node.create_subscription(JointState, "tracking_error", self._on_error, qos.with_depth(qos.TRACKING_ERROR, deep))
        self.trajectory_pub = node.create_publisher(JointTrajectory, "joint_trajectory", qos.JOINT_TRAJECTORY)
        self.state_pub = node.create_publisher(JointState, "joint_states", qos.JOINT_STATES) if feeder else None

    def _on_state(self, msg):
        self.states[to_ns(msg.header.stamp)] = (np.array(msg.position), np.array(msg.velocity),
                                                   np.array(msg.effort))

    def _on_command(self, msg):
        self.command_names = list(msg.name)
        self.commands[to_ns(msg.header.stamp)] = np.array(msg.effort)

    def _on_error(self, msg):
        self.errors[to_ns(msg.header.stamp)] = (np.array(msg.position), np.array(msg.velocity))

    # --- helpers -------------------------------------------------------------------------

    trajectory = staticmethod(make_trajectory)

    def log_has(self, proc, text: str, timeout: float = 5.0, count: int = 1) -> bool:
        return log_has(proc, text, self.tn, timeout, count)

    def wait_connected(self, timeout: float = 30.0) -> None:
        """Until the controller subscribes to joint_trajectory (and joint_states when feeding)."""
        def ready():
            ok = self.trajectory_pub.get_subscription_count() > 0
            if self.state_pub is not None:
                ok = ok and self.state_pub.get_subscription_count() > 0
            return ok
        assert self.tn.spin_until(ready, timeout), "controller did not subscribe in time"

    def latest_stamp(self) -> int | None:
        return max(self.errors) if self.errors else None

    def wait_for_sim_time(self, t_ns: int, timeout: float) -> bool:
        """Until every stream the probe records reaches stamp ``t_ns``. The streams arrive
        separately: a reliable reader holds back the samples after one it is still repairing,
        so one stream can lag the others by a repair (up to a writer heartbeat period)."""
        streams = [self.errors, self.commands] + ([] if self.state_pub is not None else [self.states])
        return self.tn.spin_until(lambda: all(s and max(s) >= t_ns for s in streams), timeout)

    def send(self, msg) -> None:
        self.trajectory_pub.publish(msg)
        self.tn.spin(0.05)

    def feed(self, t_ns: int, q, qdot=None, names=None, timeout: float = 10.0):
        """Publish one state stamped t_ns and wait for the command answering it (or None)."""
        from sensor_msgs.msg import JointState

        msg = JointState(name=list(names) if names is not None else [f"joint{j}" for j in range(1, 7)],
                         position=[float(v) for v in q],
                         velocity=[float(v) for v in (np.zeros(6) if qdot is None else qdot)])
        msg.header.stamp = time_from_ns(t_ns)
        self.state_pub.publish(msg)
        if self.tn.spin_until(lambda: t_ns in self.commands and t_ns in self.errors, timeout):
            return self.commands[t_ns], self.errors[t_ns]
        return None


def log_has(proc, text: str, test_node=None, timeout: float = 5.0, count: int = 1) -> bool:
    """Wait until the process's log contains ``text`` (at least ``count`` times)."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.log_text().count(text) >= count:
            return True
        if test_node is not None:
            test_node.spin(0.05)
        else:
            time.sleep(0.05)
    return proc.log_text().count(text) >= count


@pytest.fixture
def probe(ros_node):
    return ControllerProbe(ros_node)


@pytest.fixture
def cdr_writer():
    """``trajectory_cdr`` (the test modules cannot import this conftest: importlib mode)."""
    return trajectory_cdr


@pytest.fixture
def feeder(ros_node):
    return ControllerProbe(ros_node, feeder=True)


@pytest.fixture
def trajectory_maker():
    """``make_trajectory`` (the test modules cannot import this conftest: importlib mode)."""
    return make_trajectory
