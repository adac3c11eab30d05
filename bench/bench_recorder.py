"""Bench: simulator + controller + recorder for SIM_SECONDS of simulated time.

Prints, per topic, messages recorded in the bag against messages an independent probe
subscriber (reliable, deep queue) received from the publishers, the gaps in the 1 kHz stamps
of the bag, and the recorder's CPU share (psutil, over the run, in % of one core and of the
machine). Usage: source scripts/env.sh && python bench/bench_recorder.py [SIM_SECONDS]
"""

from __future__ import annotations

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


def main() -> int:
    sim_seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    domain, _lock = acquire_domain_id()
    out_dir = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    bag_path = out_dir / "run.mcap"
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    probe = TestNode(domain, "bench_probe")
    seen = {t: 0 for t in TOPICS}
    sim_now = [0.0]
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    clock_qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)  # the simulator's /clock QoS

    def counter(topic):
        def cb(msg):
            seen[topic] += 1
            if topic == "/clock":
                sim_now[0] = msg.clock.sec + 1e-9 * msg.clock.nanosec
        return cb

    for topic in TOPICS:
        probe.node.create_subscription(Clock if topic == "/clock" else JointState, topic, counter(topic),
                                       clock_qos if topic == "/clock" else qos)
    with ProcessGroup(env=ros_environment(domain), log_dir=out_dir / "logs") as group:
        rec = group.start("cea_arm_bag", "recorder", ["--ros-args", "-p", f"output:={bag_path}",
                                                       "-p", "use_sim_time:=true"])
        time.sleep(3.0)  # recorder and probe up before the first state
        group.start("cea_arm_control", "controller", [])
        time.sleep(1.0)
        group.start("cea_arm_sim", "sim", [])
        ps = psutil.Process(rec.popen.pid)
        cpu0 = ps.cpu_times()
        wall0 = time.monotonic()
        deadline = wall0 + 20 * sim_seconds + 60
        while sim_now[0] < sim_seconds and time.monotonic() < deadline:
            probe.spin(0.2)
        for proc in group.processes[1:]:
            group.stop(proc)
        probe.spin(2.0)
        cpu1 = ps.cpu_times()
        wall1 = time.monotonic()
        group.stop(rec)
    probe.close()
    cpu = (cpu1.user + cpu1.system) - (cpu0.user + cpu0.system)
    share = 100 * cpu / (wall1 - wall0)
    print(f"simulated {sim_now[0]:.3f} s in {wall1 - wall0:.1f} s wall; bag {bag_path}")
    from cea_arm_model import load_params

    with BagReader(bag_path) as bag:
        run = load_run(bag, load_params().joint_names)
        print(f"{'topic':20s} {'recorded':>10s} {'probe received':>15s} {'diff':>6s}")
        for topic in TOPICS:
            n = bag.topics[topic].message_count if topic in bag.topics else 0
            print(f"{topic:20s} {n:10d} {seen[topic]:15d} {n - seen[topic]:6d}")
    for name, stream in run.items():
        print(check_gaps(stream.t, 1e-3, f"no gaps in {name}").line())
    print(f"recorder CPU: {share:.1f} % of one core ({share / psutil.cpu_count():.1f} % of the machine's "
          f"{psutil.cpu_count()} cores) over {wall1 - wall0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
