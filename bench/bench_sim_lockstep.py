"""Lockstep over DDS: the sim node and a controller-like process (effort = G(q)) in the loop.

Starts ``sim`` (mode lockstep, 1 kHz, 0.1 ms physics step) and
``python -m cea_arm_control.gravity_responder`` as separate processes, waits for the loop to
start, then lets it run ``window`` s and prints the simulator's own count of simulated
time / wall time since the first command (from its shutdown diagnostics line). Goal: sim/wall >= 1.
Usage: .venv/bin/python bench/bench_sim_lockstep.py [window_wall_seconds]
(uses $ROS_DOMAIN_ID if set, else a free test domain).
"""

import os
import re
import sys
import time

import psutil
from sensor_msgs.msg import JointState

from cea_arm_ros.testing import TestNode
from sim_processes import bench_processes, last_diagnostics, start_responder


def main():
    window = float(sys.argv[1]) if len(sys.argv) > 1 else 10.0
    with bench_processes("bench_sim_lockstep") as (domain, group):
        probe = TestNode(domain, "bench_probe")
        samples = []   # (wall receive time [s], stamp [ns])
        probe.node.create_subscription(
            JointState, "joint_states",
            lambda m: samples.append((time.monotonic(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)), 100)
        sim = group.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep"])
        responder = start_responder(group)
        if not probe.spin_until(lambda: len(samples) > 0 and samples[-1][1] > 200 * 10**6, 60.0):
            print("lockstep: the loop did not start within 60 s; sim log:\n" + sim.log_text()[-2000:])
            return 1
        stamp_at_start = samples[-1][1]
        probe.close()                        # measure without an extra subscriber in the loop
        procs = [psutil.Process(p.popen.pid) for p in (sim, responder)]
        cpu0 = [sum(p.cpu_times()[:2]) for p in procs]
        time.sleep(window)
        cpu1 = [sum(p.cpu_times()[:2]) for p in procs]
        load = os.getloadavg()[0]
        group.close()
    line = last_diagnostics(sim, "lockstep")
    if line is None:
        return 1
    match = re.search(r"since the first command: ([0-9.]+) s simulated in ([0-9.]+) s wall", line)
    simulated, wall = float(match.group(1)), float(match.group(2))
    print(f"lockstep: {simulated:.3f} s simulated in {wall:.3f} s wall (sim + responder processes over DDS)")
    print(f"lockstep: sim/wall = {simulated / wall:.3f}  (goal >= 1), one 1 ms period per "
          f"{wall / simulated * 1e3:.0f} us wall; load average {load:.2f} on {os.cpu_count()} cores")
    periods = (simulated - stamp_at_start * 1e-9) * 1000      # about the periods in the CPU window
    sim_us, resp_us = ((c1 - c0) / periods * 1e6 for c0, c1 in zip(cpu0, cpu1))
    print(f"lockstep: CPU per 1 ms period: sim {sim_us:.0f} us, responder {resp_us:.0f} us "
          f"(they alternate, so an idle machine runs at most about {1e3 / (sim_us + resp_us):.2f} x real time "
          f"before DDS latency)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
