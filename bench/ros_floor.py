"""The floor of this machine's ROS round trip: two rclpy processes and nothing else.

A *pinger* (the simulator's place) publishes a ``sensor_msgs/JointState`` of six joints
(position, velocity, effort) on ``joint_states`` and waits for the ``effort_commands``
JointState stamped the same before it publishes the next; an *answerer* (the controller's
place) answers each state with six efforts under that stamp. Same message types, topics
and QoS as the stack's lockstep pair (``cea_arm_ros.qos``), same transport (Fast DDS, shared
memory between processes of one host), no physics, no control law, no checks. Each role
runs in a process of its own, with ``SingleThreadedExecutor`` (rclpy's default) or
``EventsExecutor`` (the stack's 1 kHz nodes).

``measure_floor(group, seconds, executor)`` runs one pair in a ``ProcessGroup`` and
returns a ``Floor``: round trips per wall second, and each process's CPU per round trip.
Run alone (``python bench/ros_floor.py [seconds]``) it prints both executors.
"""

from __future__ import annotations

import argparse
import array
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import psutil
from timing import load_line

EXECUTORS = ("single_threaded", "events")
_RESULT = re.compile(r"floor result: (\d+) round trips in ([0-9.]+) s wall, ([0-9.]+) s CPU")


@dataclass
class Floor:
    """One floor measurement: ``round_trips`` per ``wall`` seconds, CPU [s] of each role."""

    executor: str
    round_trips: int
    wall: float
    pinger_cpu: float
    answerer_cpu: float

    @property
    def rate(self) -> float:
        """Round trips per wall second (a lockstep pair's periods per second cannot beat it)."""
        return self.round_trips / self.wall

    def cpu_us(self) -> tuple[float, float]:
        """CPU per round trip [us]: (pinger, answerer)."""
        return (self.pinger_cpu / self.round_trips * 1e6, self.answerer_cpu / self.round_trips * 1e6)

    def line(self) -> str:
        pinger, answerer = self.cpu_us()
        return (f"floor ({self.executor}): {self.rate:.0f} round trips/s, i.e. {self.rate / 1000:.3f} x real time "
                f"at 1 kHz; CPU per round trip: pinger {pinger:.0f} us, answerer {answerer:.0f} us")


def measure_floor(group, seconds: float, executor: str, timeout: float = 60.0) -> Floor:
    """Run a pinger and an answerer (``executor``) in ``group`` for ``seconds`` of wall time
    after the first answer; ``RuntimeError`` with the pinger's log if it gives no result."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, not {executor!r}")
    script = str(Path(__file__).resolve())
    answerer = group.start_command([sys.executable, script, "--role", "answerer", "--executor", executor],
                                   name=f"floor_answerer_{executor}")
    pinger = group.start_command([sys.executable, script, "--role", "pinger", "--executor", executor,
                                  "--seconds", str(seconds)], name=f"floor_pinger_{executor}")
    answerer_cpu = psutil.Process(answerer.popen.pid)
    deadline = time.monotonic() + timeout + seconds
    cpu_at_start = match = None
    while time.monotonic() < deadline and pinger.running and match is None:
        time.sleep(0.05)
        log = pinger.log_text()
        if cpu_at_start is None and "floor started" in log:
            cpu_at_start = sum(answerer_cpu.cpu_times()[:2])
        match = _RESULT.search(log)
    answerer_seconds = sum(answerer_cpu.cpu_times()[:2]) - (cpu_at_start or 0.0)
    match = match or _RESULT.search(pinger.log_text())
    group.stop(pinger)
    group.stop(answerer)
    if match is None or cpu_at_start is None:
        raise RuntimeError(f"floor ({executor}): no result; pinger log:\n{pinger.log_text()[-2000:]}")
    trips, wall, cpu = int(match.group(1)), float(match.group(2)), float(match.group(3))
    return Floor(executor, trips, wall, cpu, answerer_seconds)


# ----- the two roles (each in a process of its own) -------------------------------------
def _executor(name: str, context):
    from cea_arm_ros.node_main import make_executor

    return make_executor(context, events=(name == "events"))


def _joint_state(names, stamp_ns: int):
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name = list(names)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    return msg


def _run_answerer(executor_name: str) -> int:
    import rclpy
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos

    rclpy.init()
    node = rclpy.create_node("floor_answerer", start_parameter_services=False)
    command = JointState()
    command.name = [f"joint{i}" for i in range(1, 7)]
    command.effort = array.array("d", [0.0] * 6)
    pub = node.create_publisher(JointState, "effort_commands", qos.EFFORT_COMMANDS_WRITER)

    def on_state(msg: JointState) -> None:
        command.header.stamp = msg.header.stamp
        pub.publish(command)

    node.create_subscription(JointState, "joint_states", on_state, qos.JOINT_STATES)
    executor = _executor(executor_name, node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=0.1)  # (EventsExecutor.spin() answered nothing here)
    except KeyboardInterrupt:
        pass
    return 0


def _run_pinger(executor_name: str, seconds: float) -> int:
    import rclpy
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos

    rclpy.init()
    node = rclpy.create_node("floor_pinger", start_parameter_services=False)
    names = [f"joint{i}" for i in range(1, 7)]
    state = _joint_state(names, 0)
    state.position = array.array("d", [0.0] * 6)
    state.velocity = array.array("d", [0.0] * 6)
    state.effort = array.array("d", [0.0] * 6)
    pub = node.create_publisher(JointState, "joint_states", qos.JOINT_STATES_WRITER)
    progress = {"stamp": 0, "trips": 0, "start": None, "cpu0": 0.0}
    done = Future()

    def publish(stamp_ns: int) -> None:
        state.header.stamp.sec, state.header.stamp.nanosec = divmod(stamp_ns, 10**9)
        pub.publish(state)

    def on_command(msg: JointState) -> None:
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        if stamp != progress["stamp"] or done.done():
            return
        now = time.monotonic()
        if progress["start"] is None:
            progress["start"], progress["cpu0"] = now, time.process_time()
            print("floor started", flush=True)
        else:
            progress["trips"] += 1
        if now - progress["start"] >= seconds:
            done.set_result(True)
            return
        progress["stamp"] = stamp + 1_000_000
        publish(progress["stamp"])

    def first_state() -> None:
        """State 0 until it is answered (the answerer's reader may match after it was sent)."""
        if progress["start"] is None and pub.get_subscription_count() > 0:
            publish(0)

    node.create_subscription(JointState, "effort_commands", on_command, qos.EFFORT_COMMANDS_SIM)
    node.create_timer(0.5, first_state)
    executor = _executor(executor_name, node.context)
    executor.add_node(node)
    while not done.done():
        executor.spin_once(timeout_sec=0.1)
    wall = time.monotonic() - progress["start"]
    cpu = time.process_time() - progress["cpu0"]
    print(f"floor result: {progress['trips']} round trips in {wall:.6f} s wall, {cpu:.6f} s CPU", flush=True)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("seconds", nargs="?", type=float, default=5.0, help="wall time measured per executor [s]")
    parser.add_argument("--role", choices=("pinger", "answerer"), help=argparse.SUPPRESS)
    parser.add_argument("--executor", choices=EXECUTORS, default="single_threaded", help=argparse.SUPPRESS)
    parser.add_argument("--seconds", dest="role_seconds", type=float, default=5.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == "answerer":
        return _run_answerer(args.executor)
    if args.role == "pinger":
        return _run_pinger(args.executor, args.role_seconds)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from sim_processes import bench_processes

    with bench_processes("ros_floor") as (_domain, group):
        for executor in EXECUTORS:
            print(measure_floor(group, args.seconds, executor).line(), flush=True)
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
