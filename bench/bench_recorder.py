"""Bench: simulator + controller + recorder for SIM_SECONDS of simulated time; messages lost.

Default: lockstep, with an independent probe subscriber (reliable, deep queue) counting what
the publishers sent; prints per topic messages recorded against the probe's count.
``--stress``: one CPU-bound process per core beside the stack, no probe (it would be load of
its own); runs lockstep and realtime one after the other (``--mode`` picks one).

In both, the losses per reliable topic come from the bag itself: each message carries the
DDS publication sequence number of its writer (1, 2, 3, ... per writer; one writer per
topic here, started after the recorder), so ``lost = last - recorded`` counts every message
published but not recorded, the first ones included. Also printed: the gaps in the 1 kHz
stamps of the bag, the recorder's own loss report and its CPU share (psutil).

Usage: source scripts/env.sh && python bench/bench_recorder.py [SIM_SECONDS] [--stress] [--mode lockstep|realtime]
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import tempfile
import time
from pathlib import Path

import psutil

from cea_arm_bag import BagReader
from cea_arm_bag.run_check import check_gaps
from cea_arm_bag.run_data import load_run
from cea_arm_ros.processes import ProcessGroup, ros_environment
from cea_arm_ros.testing import TestNode, acquire_domain_id

TOPICS = ("/joint_states", "/effort_commands", "/tracking_error", "/clock")
#: Reliable topics, each with one writer: every one of their messages must reach the bag.
RELIABLE = ("/joint_states", "/effort_commands", "/tracking_error")


def _spin() -> None:
    while True:
        pass


def bag_losses(bag) -> dict:
    """Per reliable topic: (recorded, last sequence number, lost = last - recorded)."""
    out = {}
    for topic in RELIABLE:
        seqs = bag.sequences(topic) if topic in bag.topics else []
        last = max(seqs) if seqs else 0
        out[topic] = (len(seqs), last, last - len(set(seqs)))
    return out


def run(mode: str, sim_seconds: float, with_probe: bool, domain: int) -> dict:
    """One run of the stack in ``mode``; prints its table and returns {topic: lost}."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos as profiles
    from cea_arm_ros.polled import passive_subscription, take_newest

    out_dir = Path(tempfile.mkdtemp(prefix=f"bench_recorder_{mode}_"))
    bag_path = out_dir / "run.mcap"
    probe = TestNode(domain, f"bench_probe_{mode}")
    seen = {t: 0 for t in TOPICS}
    sim_now = [0.0]

    def counter(topic):
        def cb(msg):
            seen[topic] += 1
            if topic == "/clock":
                sim_now[0] = msg.clock.sec + 1e-9 * msg.clock.nanosec
        return cb

    clock_sub = None
    if with_probe:
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        clock_qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)  # the simulator's /clock QoS
        for topic in TOPICS:
            probe.node.create_subscription(Clock if topic == "/clock" else JointState, topic, counter(topic),
                                           clock_qos if topic == "/clock" else deep)
    else:  # only the simulated time, taken now and then (no per-message cost)
        clock_sub = passive_subscription(probe.node, Clock, "/clock", profiles.CLOCK)
    with ProcessGroup(env=ros_environment(domain), log_dir=out_dir / "logs") as group:
        rec = group.start("cea_arm_bag", "recorder", ["--ros-args", "-p", f"output:={bag_path}",
                                                       "-p", "use_sim_time:=true"])
        time.sleep(3.0)  # recorder (and probe) up before the first message
        group.start("cea_arm_control", "controller", [])
        time.sleep(1.0)
        # start_subscribers 2: time 0 waits for the controller and the recorder.
        group.start("cea_arm_sim", "sim", ["--ros-args", "-p", f"mode:={mode}", "-p", "start_subscribers:=2"])
        ps = psutil.Process(rec.popen.pid)
        cpu0 = ps.cpu_times()
        wall0 = time.monotonic()
        deadline = wall0 + 20 * sim_seconds + 60
        while sim_now[0] < sim_seconds and time.monotonic() < deadline:
            probe.spin(0.2)
            if clock_sub is not None:
                newest = take_newest(clock_sub)
                if newest is not None:
                    sim_now[0] = newest.clock.sec + 1e-9 * newest.clock.nanosec
        for proc in group.processes[1:]:
            group.stop(proc)
        probe.spin(2.0)
        cpu1 = ps.cpu_times()
        wall1 = time.monotonic()
        group.stop(rec)
        rec_log = rec.log_text()
    probe.close()
    cpu = (cpu1.user + cpu1.system) - (cpu0.user + cpu0.system)
    share = 100 * cpu / (wall1 - wall0)
    print(f"\n{mode}: simulated {sim_now[0]:.3f} s in {wall1 - wall0:.1f} s wall; bag {bag_path}")
    from cea_arm_model import load_params

    with BagReader(bag_path) as bag:
        run_arrays = load_run(bag, load_params().joint_names)
        losses = bag_losses(bag)
        print(f"{'topic':20s} {'recorded':>10s} {'published':>10s} {'lost':>6s}"
              + (f" {'probe received':>15s}" if with_probe else ""))
        for topic in TOPICS:
            n = bag.topics[topic].message_count if topic in bag.topics else 0
            if topic in losses:
                _, last, lost = losses[topic]
                row = f"{topic:20s} {n:10d} {last:10d} {lost:6d}"
            else:
                row = f"{topic:20s} {n:10d} {'(best effort)':>17s}"
            print(row + (f" {seen[topic]:15d}" if with_probe else ""))
    for name, stream in run_arrays.items():
        if mode == "realtime" and name != "joint_states":
            continue  # in realtime the controller answers the newest state only: its stamps skip some
        print(check_gaps(stream.t, 1e-3, f"no gaps in {name}").line())
    reported = [x for x in rec_log.splitlines() if "never received" in x]
    print("recorder's loss report: " + (reported[-1].split("]: ")[-1] if reported else "none"))
    print(f"recorder CPU: {share:.1f} % of one core ({share / psutil.cpu_count():.1f} % of the machine's "
          f"{psutil.cpu_count()} cores) over {wall1 - wall0:.1f} s; load average {os.getloadavg()[0]:.2f}")
    return {t: v[2] for t, v in losses.items()}


def main() -> int:
    argv = sys.argv[1:]
    stress = "--stress" in argv
    modes = ["lockstep", "realtime"] if stress else ["lockstep"]
    if "--mode" in argv:
        modes = [argv[argv.index("--mode") + 1]]
        if modes[0] not in ("lockstep", "realtime"):
            print(f"--mode: lockstep or realtime, got {modes[0]}")
            return 2
    numbers = [a for a in argv if a.replace(".", "", 1).isdigit()]
    sim_seconds = float(numbers[0]) if numbers else 60.0
    domain, _lock = acquire_domain_id()
    hogs = []
    if stress:
        hogs = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(os.cpu_count() or 1)]
        for h in hogs:
            h.start()
        print(f"stress: {len(hogs)} CPU-bound processes (one per core) beside the stack")
    totals = {}
    try:
        for mode in modes:
            totals[mode] = run(mode, sim_seconds, with_probe=not stress, domain=domain)
    finally:
        for h in hogs:
            h.terminate()
    print("\nlost on the reliable topics: " + "; ".join(
        f"{mode} " + ", ".join(f"{t} {n}" for t, n in lost.items()) for mode, lost in totals.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
