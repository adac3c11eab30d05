"""CPU cost of the 3D view: the ``arm_markers`` node beside the 1 kHz simulator loop.

Starts ``sim`` (realtime at 1 kHz; ``BENCH_MODE=lockstep`` for lockstep) and the G(q)
responder (``python -m cea_arm_control.gravity_responder``, with an effort offset so the
arm moves), then ``arm_markers`` (``rate`` 30 Hz, or ``BENCH_RATE``); waits until the loop
runs and markers come, then measures for ``window`` s of wall time the CPU (user +
system, psutil) of each process and prints the markers node's CPU as a ratio to the
simulator's in the same window, and its CPU per published frame. Goal: small beside the 1 kHz loop (ratio well below 1).
First, in this process, the cost of one frame's message on 300 seeded random poses (trail of 90,
a plan of 100 points and a goal, as in a run): the node's path (``MarkerBuilder.serialized``, a
serialized template rewritten with numpy) against building the rclpy message and converting it
(``serialize_message(MarkerBuilder.build(...))``, what publishing the message object costs), as
a ratio measured in the same run.
Usage: .venv/bin/python bench/bench_arm_markers.py [window_wall_seconds]   (default 20)
(uses $ROS_DOMAIN_ID if set, else a free test domain).
"""

import os
import sys
import tempfile
import time
from pathlib import Path

import psutil
from visualization_msgs.msg import MarkerArray

from cea_arm_ros.processes import ProcessGroup, domain_id_from_environment, ros_environment
from cea_arm_ros.testing import TestNode

RATE = float(os.environ.get("BENCH_RATE", "30"))
MODE = os.environ.get("BENCH_MODE", "realtime")
OFFSET = "effort_offset:=[2.0, -2.0, 1.0, 0.5, -0.5, 0.2]"


def cpu_seconds(proc: psutil.Process) -> float:
    times = proc.cpu_times()
    return times.user + times.system


def frame_costs(n: int = 300) -> None:
    """Print the CPU per frame of the template path and of rclpy's conversion of the message."""
    import numpy as np
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message

    from cea_arm_bringup.arm_markers import MarkerBuilder
    from cea_arm_model import load_params, tool_position
    from cea_arm_model.arm_geometry import arm_pose, reach, tool_path

    params = load_params()
    q = np.random.default_rng(0).uniform(params.q_min, params.q_max, size=(n, 6))
    poses = [arm_pose(params, row) for row in q]
    costs = {}
    for name in ("template", "rclpy"):
        builder = MarkerBuilder(reach(params), 90)
        builder.set_plan(tool_path(params, q, 100))
        builder.set_goal(tool_position(params, q[-1]))
        builder.serialized(poses[0], Time())                 # the template, made once
        t0 = time.process_time()
        for k, pose in enumerate(poses):
            stamp = Time(sec=k)
            if name == "template":
                builder.serialized(pose, stamp)
            else:
                serialize_message(builder.build(pose, stamp))
        costs[name] = (time.process_time() - t0) / n
    t0 = time.process_time()
    for row in q:
        arm_pose(params, row)
    geometry = (time.process_time() - t0) / n
    print(f"one frame's message: template {1e3 * costs['template']:.3f} ms, rclpy message + conversion "
          f"{1e3 * costs['rclpy']:.3f} ms (ratio {costs['template'] / costs['rclpy']:.2f}); the geometry "
          f"(arm_pose) {1e3 * geometry:.3f} ms more for both")


def main():
    window = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    frame_costs()
    domain, lock = domain_id_from_environment()
    log_dir = Path(tempfile.mkdtemp(prefix="bench_arm_markers_"))
    probe = TestNode(domain, "bench_probe")
    frames = []
    probe.node.create_subscription(MarkerArray, "arm_markers", frames.append, 10)
    with ProcessGroup(env=ros_environment(domain), log_dir=log_dir) as group:
        sim = group.start("cea_arm_sim", "sim", ["--ros-args", "-p", f"mode:={MODE}"])
        responder = group.start_command([sys.executable, "-m", "cea_arm_control.gravity_responder",
                                         "--ros-args", "-p", OFFSET], name="responder")
        markers = group.start("cea_arm_bringup", "arm_markers", ["--ros-args", "-p", f"rate:={RATE}"])
        if not probe.spin_until(lambda: len(frames) >= 30, 120.0):
            print("arm_markers: no markers within 120 s; logs in", log_dir)
            return 1
        probe.close()                        # measure without the probe's subscription
        procs = {p.name: psutil.Process(p.popen.pid) for p in (sim, responder, markers)}
        stamp0 = frames[-1].markers[0].header.stamp
        cpu0 = {name: cpu_seconds(p) for name, p in procs.items()}
        wall0 = time.monotonic()
        time.sleep(window)
        cpu1 = {name: cpu_seconds(p) for name, p in procs.items()}
        wall = time.monotonic() - wall0
        load = os.getloadavg()[0]
        group.close()
    line = [x for x in sim.log_text().splitlines() if "diagnostics:" in x][-1]
    simulated = float(line.split("t=")[1].split(" s")[0]) - (stamp0.sec + 1e-9 * stamp0.nanosec)
    used = {name: cpu1[name] - cpu0[name] for name in procs}
    print(f"arm_markers: {window:.0f} s wall window, {simulated:.2f} s simulated (sim/wall {simulated / wall:.2f}); "
          f"load average {load:.2f} on {os.cpu_count()} cores")
    for name, seconds in used.items():
        print(f"  {name:<12} CPU {seconds:6.2f} s = {100 * seconds / wall:5.1f} % of one core")
    frames_sent = RATE * wall                # one per timer tick: the running loop's state is always new
    print(f"arm_markers / sim CPU ratio: {used['arm_markers'] / used['sim']:.3f}  (goal: small, well below 1); "
          f"{1e3 * used['arm_markers'] / frames_sent:.2f} ms of CPU per frame at {RATE:g} Hz "
          f"(BENCH_RATE=1: the cost of receiving the 1 kHz joint_states alone)")
    if lock is not None:
        lock.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
