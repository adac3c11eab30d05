"""Bench: what a SIGKILLed reader costs a 1 kHz reliable publisher, per writer history depth.

For each depth: a publisher process (a 1 kHz reliable JointState writer keeping DEPTH samples,
each ``publish()`` timed) and a reliable subscriber process; after a few seconds the
subscriber is killed with SIGKILL (or SIGINT with ``--sigint``). Prints the publish() time
before the kill, from the kill until the subscriber is unmatched (its participant's lease
expiring), and after. Usage:

    source scripts/env.sh && python bench/bench_dead_reader.py [DEPTH ...] [--sigint]   (default 10 1000)

(uses $ROS_DOMAIN_ID if set, else a free test domain; FASTRTPS_DEFAULT_PROFILES_FILE, if set,
reaches both processes, e.g. to try another participant lease duration.)
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from sim_processes import bench_processes

PUBLISHER = r"""
import sys, time
import rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
depth, seconds, kill_at = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = rclpy.create_node("dead_reader_pub")
pub = node.create_publisher(JointState, "dead_reader_states", QoSProfile(depth=depth))
msg = JointState(name=[f"joint{i}" for i in range(1, 7)], position=[0.0] * 6, velocity=[0.0] * 6, effort=[0.0] * 6)
while pub.get_subscription_count() == 0:
    time.sleep(0.01)
rec = []
t0 = time.monotonic(); nxt = t0; n = 0; told = False
while time.monotonic() - t0 < seconds:
    nxt += 0.001
    d = nxt - time.monotonic()
    if d > 0: time.sleep(d)
    elif d < -0.05: nxt = time.monotonic()
    if not told and time.monotonic() - t0 >= kill_at:
        print("KILL", flush=True); told = True
    a = time.monotonic()
    pub.publish(msg); n += 1
    rec.append((a - t0, time.monotonic() - a, pub.get_subscription_count() if n % 20 == 0 else -1))
unmatched = next((t for t, _, s in rec if s == 0 and t > kill_at), None)
def stats(name, lo, hi):
    ds = sorted(d for t, d, _ in rec if lo <= t < hi)
    if ds:
        print(f"  {name:18s} {len(ds):6d} publishes, mean {1e6 * sum(ds) / len(ds):7.1f} us, "
              f"p99 {1e3 * ds[int(0.99 * len(ds))]:6.2f} ms, max {1e3 * ds[-1]:7.1f} ms", flush=True)
print(f"depth {depth}: reader killed at {kill_at:.1f} s, unmatched "
      + (f"{unmatched - kill_at:.2f} s after" if unmatched else "never (within the run)"))
stats("before the kill", 1.0, kill_at)
stats("kill .. unmatched", kill_at, unmatched or 1e9)
if unmatched:
    stats("after unmatched", unmatched, 1e9)
"""

SUBSCRIBER = r"""
import rclpy
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node("dead_reader_sub")
node.create_subscription(JointState, "dead_reader_states", lambda m: None, QoSProfile(depth=2000))
rclpy.spin(node)
"""


def main() -> int:
    args = sys.argv[1:]
    sig = signal.SIGINT if "--sigint" in args else signal.SIGKILL
    depths = [int(a) for a in args if a.isdigit()] or [10, 1000]
    kill_at, seconds = 5.0, 30.0
    with bench_processes("bench_dead_reader") as (_domain, group):
        for depth in depths:
            sub = group.start_command([sys.executable, "-c", SUBSCRIBER], name=f"sub_{depth}")
            pub = subprocess.Popen([sys.executable, "-u", "-c", PUBLISHER, str(depth), str(seconds), str(kill_at)],
                                   env=group.env, stdout=subprocess.PIPE, text=True)
            for line in pub.stdout:
                if line.startswith("KILL"):
                    sub.popen.send_signal(sig)
                    print(f"(signal {sig.name} to the subscriber)", flush=True)
                else:
                    print(line, end="", flush=True)
            pub.wait()
            group.stop(sub)
            time.sleep(1.0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
