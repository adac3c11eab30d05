"""How long a new process takes to match the readers already running, and its first message
to be acknowledged by all of them: the stack's Fast DDS profile
(``cea_arm_ros/config/fastdds_profile.xml``: participants re-announced every 0.25 s) against
the same profile with Fast DDS's default announcement period (3 s), alternating in the same
run. ``--heartbeat S`` also gives the stack's side a reliable writer heartbeat of S seconds
(Fast DDS's default, 3 s, on both sides otherwise: readers acknowledge on a heartbeat).

``readers`` processes each subscribe ``std_msgs/String`` on one topic; then, ``rounds`` times
per profile (readers and writer with that profile, two blocks each, alternating), a new
process creates a writer on it and waits until it has matched all of them (the demo's simulator, started last, waits so for its ``joint_states`` readers). Prints
the median and largest wall time from the writer's creation to the last match, and their
ratio stack / default (goal: well below 1).
Usage: python bench/bench_discovery.py [--readers N] [--rounds N]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from cea_arm_ros.processes import discovery_profile, domain_id_from_environment, ros_environment
from timing import load_line

READER = """
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("reader_%d" % __import__("os").getpid())
node.create_subscription(String, "bench_discovery", lambda m: None, 10)
try:
    while rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.1)
except Exception:  # the shutdown on SIGTERM
    pass
"""
WRITER = """
import sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("writer")
pub = node.create_publisher(String, "bench_discovery", 10)
t0 = time.monotonic()
while pub.get_subscription_count() < int(sys.argv[1]) and time.monotonic() - t0 < 30.0:
    time.sleep(0.002)
matched = time.monotonic() - t0
from rclpy.duration import Duration
time.sleep(0.2)
t1 = time.monotonic()
pub.publish(String(data="x"))
acked = pub.wait_for_all_acked(Duration(seconds=10))
print(f"matched {pub.get_subscription_count()} in {matched:.4f} s; acknowledged {acked} in {time.monotonic() - t1:.4f} s")
"""
#: Fast DDS's default announcement period [s], written into a copy of the stack's profile.
DEFAULT_PERIOD = 3


def match_time(env: dict, readers: int) -> tuple[float, float]:
    """Wall times [s] a new process's writer takes to match ``readers`` readers, and then
    until every reader has acknowledged one message (``wait_for_all_acked``)."""
    out = subprocess.run([sys.executable, "-c", WRITER, str(readers)], env=env, capture_output=True, text=True,
                         timeout=60).stdout
    found = re.search(r"matched (\d+) in ([0-9.]+) s; acknowledged (\w+) in ([0-9.]+) s", out)
    if found is None or int(found.group(1)) < readers or found.group(3) != "True":
        raise RuntimeError(f"the writer did not match {readers} readers within 30 s, or its message was "
                           f"not acknowledged within 10 s: {out[-500:]}")
    return float(found.group(2)), float(found.group(4))


def default_profile(stack_profile: Path, folder: Path) -> Path:
    """A copy of the stack's profile with Fast DDS's default announcement period."""
    text = re.sub(r"<leaseAnnouncement>.*?</leaseAnnouncement>",
                  f"<leaseAnnouncement><sec>{DEFAULT_PERIOD}</sec><nanosec>0</nanosec></leaseAnnouncement>",
                  stack_profile.read_text(), flags=re.S)
    path = folder / "fast_dds_default_announcements.xml"
    path.write_text(text)
    return path


def with_heartbeat(stack_profile: Path, folder: Path, seconds: float) -> Path:
    """A copy of the stack's profile whose default data writer has a heartbeat of ``seconds``."""
    sec, nanosec = int(seconds), int(round((seconds - int(seconds)) * 1e9))
    writer = (f'<data_writer profile_name="bench_writer" is_default_profile="true"><times><heartbeatPeriod>'
              f'<sec>{sec}</sec><nanosec>{nanosec}</nanosec></heartbeatPeriod></times></data_writer>')
    path = folder / "stack_with_heartbeat.xml"
    path.write_text(stack_profile.read_text().replace("</profiles>", writer + "\n  </profiles>"))
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--readers", type=int, default=5, help="reader processes already running (default 5)")
    parser.add_argument("--rounds", type=int, default=8, help="new writers per profile, in two blocks (default 8)")
    parser.add_argument("--heartbeat", type=float, default=None,
                        help="a reliable writer heartbeat [s] for the stack's side (default: Fast DDS's, 3 s)")
    args = parser.parse_args()
    stack_profile = discovery_profile()
    if stack_profile is None:
        print("discovery: cea_arm_ros's profile is not installed (build first)")
        return 1
    domain, lock = domain_id_from_environment()
    with tempfile.TemporaryDirectory(prefix="bench_discovery_") as tmp:
        envs = {}
        stack = stack_profile if args.heartbeat is None else with_heartbeat(stack_profile, Path(tmp), args.heartbeat)
        for name, path in (("stack", stack), ("default", default_profile(stack_profile, Path(tmp)))):
            env = ros_environment(domain, base={k: v for k, v in os.environ.items()
                                                if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE",
                                                             "FASTDDS_DEFAULT_PROFILES_FILE")})
            env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)
            envs[name] = env
        # Readers and writer with the same profile; blocks of rounds alternate between the two.
        times = {"stack": [], "default": []}
        acks = {"stack": [], "default": []}
        blocks = [("stack", "default")[k % 2] for k in range(4)]
        try:
            for k, name in enumerate(blocks):
                readers = [subprocess.Popen([sys.executable, "-c", READER], env=envs[name])
                           for _ in range(args.readers)]
                try:
                    match_time(envs[name], args.readers)  # every reader up (not counted)
                    for _ in range(args.rounds // 2):
                        matched, acked = match_time(envs[name], args.readers)
                        times[name].append(matched)
                        acks[name].append(acked)
                finally:
                    for proc in readers:
                        proc.terminate()
                    for proc in readers:
                        proc.wait(10)
                print(f"block {k + 1}/{len(blocks)} ({name}): " +
                      ", ".join(f"{t:.3f}" for t in times[name][-(args.rounds // 2):]) + " s", flush=True)
        finally:
            if lock is not None:
                lock.close()
    med = {name: statistics.median(t) for name, t in times.items()}
    top = {name: max(t) for name, t in times.items()}
    for name in ("stack", "default"):
        print(f"discovery ({name} profile): a new writer matched {args.readers} readers in median {med[name]:.3f} s, "
              f"largest {top[name]:.3f} s over {args.rounds} rounds")
    print(f"discovery: stack / default: median {med['stack'] / med['default']:.2f}x, "
          f"largest {top['stack'] / top['default']:.2f}x (goal: well below 1)")
    ack = {name: statistics.median(t) for name, t in acks.items()}
    for name in ("stack", "default"):
        print(f"acknowledgement ({name} profile): one message acknowledged by {args.readers} readers in median "
              f"{ack[name]:.3f} s, largest {max(acks[name]):.3f} s")
    print(f"acknowledgement: stack / default: median {ack['stack'] / ack['default']:.2f}x"
          + (f" (the stack's side with a {args.heartbeat:g} s heartbeat)" if args.heartbeat is not None else
             " (both sides with Fast DDS's heartbeat)"))
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
