"""Lockstep over DDS: the sim node and its commander (a G(q) responder or the real controller).

Starts ``sim`` (mode lockstep, 1 kHz, 0.1 ms physics step) and its peer as separate processes:
``python -m cea_arm_control.gravity_responder`` (effort = G(q), nothing else) and/or
``cea_arm_control controller`` (the designed PD + gravity law holding its first state); and
``robot`` (``cea_arm_bringup container controller sim``: the same two in one process); waits
for the loop to start, lets it run ``window`` s and prints the simulator's own count of
simulated time / wall time since the first command (its shutdown diagnostics line) and each
process's CPU per period. First, in the same run, the machine's floor (``ros_floor.py``: two
rclpy processes exchanging the same messages with the stack's executor and QoS, no other
work); every figure is also printed as a ratio to it. Goals: sim/wall >= 1 with the responder,
>= 3 with the controller, as two processes and as one (issue "Faster than ever").
Usage: python bench/bench_sim_lockstep.py [window_wall_seconds] [--peer responder|controller|robot|all]
(uses $ROS_DOMAIN_ID if set, else a free test domain).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time

import psutil
from sensor_msgs.msg import JointState

from cea_arm_ros.testing import TestNode
from ros_floor import measure_floor
from sim_processes import bench_processes, last_diagnostics, start_responder
from timing import load_line

GOALS = {"responder": 1.0, "controller": 3.0, "robot": 3.0}


def run_pair(domain, group, peer: str, window: float):
    """One sim + ``peer`` lockstep run: (simulated/wall, sim CPU per period [us], peer's), or None."""
    probe = TestNode(domain, "bench_probe")
    samples = []   # (wall receive time [s], stamp [ns])
    probe.node.create_subscription(
        JointState, "joint_states",
        lambda m: samples.append((time.monotonic(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)), 100)
    if peer == "robot":   # the controller and the simulator in one process: CPU in `sim`'s column
        sim = group.start("cea_arm_bringup", "container", ["controller", "sim", "--ros-args", "-p", "mode:=lockstep"],
                          name="robot")
        other = None
    else:
        sim = group.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep"], name=f"sim_{peer}")
    if peer == "responder":
        other = start_responder(group)
    elif peer == "controller":
        other = group.start("cea_arm_control", "controller", ["--ros-args", "-p", "mode:=lockstep"],
                            name="controller")
    if not probe.spin_until(lambda: len(samples) > 0 and samples[-1][1] > 200 * 10**6, 60.0):
        print(f"lockstep ({peer}): the loop did not start within 60 s; sim log:\n" + sim.log_text()[-2000:])
        probe.close()
        return None
    stamp_at_start = samples[-1][1]
    probe.close()                        # measure without an extra subscriber in the loop
    procs = [psutil.Process(p.popen.pid) for p in (sim, other) if p is not None]
    cpu0 = [sum(p.cpu_times()[:2]) for p in procs]
    time.sleep(window)
    cpu1 = [sum(p.cpu_times()[:2]) for p in procs]
    if other is not None:
        group.stop(other)
    group.stop(sim)
    line = last_diagnostics(sim, f"lockstep ({peer})")
    if line is None:
        return None
    match = re.search(r"since the first command: ([0-9.]+) s simulated in ([0-9.]+) s wall", line)
    simulated, wall = float(match.group(1)), float(match.group(2))
    periods = (simulated - stamp_at_start * 1e-9) * 1000      # about the periods in the CPU window
    sim_us, peer_us = [(c1 - c0) / periods * 1e6 for c0, c1 in zip(cpu0, cpu1)] + [0.0] * (2 - len(procs))
    return simulated / wall, sim_us, peer_us


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("window", nargs="?", type=float, default=10.0, help="wall time measured per pair [s]")
    parser.add_argument("--peer", choices=("responder", "controller", "robot", "all"), default="all",
                        help="robot: the controller and the simulator in one process (cea_arm_bringup container controller sim)")
    args = parser.parse_args()
    peers = ("responder", "controller", "robot") if args.peer == "all" else (args.peer,)
    failed = False
    with bench_processes("bench_sim_lockstep") as (domain, group):
        floor = measure_floor(group, min(args.window, 5.0), "events")
        print(floor.line(), flush=True)
        floor_x = floor.rate / 1000.0
        pinger_us, answerer_us = floor.cpu_us()
        for peer in peers:
            result = run_pair(domain, group, peer, args.window)
            if result is None:
                failed = True
                continue
            ratio, sim_us, peer_us = result
            verdict = "met" if ratio >= GOALS[peer] else "NOT met"
            print(f"lockstep ({peer}): sim/wall = {ratio:.3f} (goal >= {GOALS[peer]:g}: {verdict}), "
                  f"{ratio / floor_x:.2f} of the floor's {floor_x:.2f}; one 1 ms period per {1e3 / ratio:.0f} us wall")
            if peer == "robot":
                print(f"lockstep (robot): CPU per 1 ms period: {sim_us:.0f} us for both nodes "
                      f"({sim_us / (pinger_us + answerer_us):.2f}x the floor's two processes)", flush=True)
                continue
            print(f"lockstep ({peer}): CPU per 1 ms period: sim {sim_us:.0f} us ({sim_us / pinger_us:.2f}x the "
                  f"floor's pinger), {peer} {peer_us:.0f} us ({peer_us / answerer_us:.2f}x the floor's answerer)",
                  flush=True)
    print(load_line())
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
