"""The simulator's command path alone: a lockstep ping-pong through each way of taking commands.

A pinger process publishes a JointState on ``state`` and, on each answer on ``cmd``, the next
one at once from the answer's callback (as the lockstep simulator does); an echo process
(``EventsExecutor``) answers each state. The pinger takes the answers

* ``raw``: with an ``EventsExecutor`` raw subscription (the simulator's way before it took
  commands from one writer);
* ``writer``: with ``cea_arm_ros.polled.WriterSubscription`` (each message with its writer's
  GID, taken on a thread of its own: the simulator's way now).

Per run: round trips per second (wall time per round trip) and the pinger's CPU per round
trip; the ways alternate, ``--rounds`` times, and the medians and median pair ratios
(writer / raw) are printed with the load average. Each run on a free ROS_DOMAIN_ID,
LOCALHOST discovery.

    source scripts/env.sh && python bench/bench_writer_subscription.py [--rounds 5] [--window 5]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time


def echo(window: float) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos

    rclpy.init()
    node = rclpy.create_node("echo")
    pub = node.create_publisher(JointState, "cmd", qos.EFFORT_COMMANDS_WRITER)
    node.create_subscription(JointState, "state", pub.publish, qos.JOINT_STATES_NEWEST, raw=False)
    executor = EventsExecutor()
    executor.add_node(node)
    end = time.monotonic() + window
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)


def ping(way: str, window: float) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos
    from cea_arm_ros.polled import WriterSubscription

    rclpy.init()
    node = rclpy.create_node("pinger")
    state = JointState(name=[f"joint{j}" for j in range(1, 7)], position=[0.0] * 6, velocity=[0.0] * 6,
                       effort=[0.0] * 6)
    pub = node.create_publisher(JointState, "state", qos.JOINT_STATES_WRITER)
    count = [0]

    def answer(*_):
        count[0] += 1
        state.header.stamp.nanosec = (count[0] * 1_000_000) % 1_000_000_000
        pub.publish(state)

    sub = (WriterSubscription(node, JointState, "cmd", qos.EFFORT_COMMANDS_SIM, answer) if way == "writer" else
           node.create_subscription(JointState, "cmd", answer, qos.EFFORT_COMMANDS_SIM, raw=True))
    peer = subprocess.Popen([sys.executable, __file__, "--echo", str(window + 10)])
    executor = EventsExecutor()
    executor.add_node(node)
    while node.count_subscribers("state") < 1 or node.count_publishers("cmd") < 1:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(1.0)
    pub.publish(state)
    for measured in (False, True):  # 1 s of warm-up, then the window
        c0, r0, t0 = count[0], resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
        while time.monotonic() - t0 < (window if measured else 1.0):
            executor.spin_once(timeout_sec=0.05)
    n, r1, wall = count[0] - c0, resource.getrusage(resource.RUSAGE_SELF), time.monotonic() - t0
    cpu = r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime
    print(f"{way} {n} {wall:.6f} {cpu:.6f} {os.getloadavg()[0]:.2f}", flush=True)
    if way == "writer":
        sub.close()
    peer.kill()
    os._exit(0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--window", type=float, default=5.0)
    parser.add_argument("--echo", type=float, help=argparse.SUPPRESS)
    parser.add_argument("--ping", choices=("raw", "writer"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo is not None:
        echo(args.echo)
        return 0
    if args.ping is not None:
        ping(args.ping, args.window)
        return 0
    from cea_arm_ros.processes import acquire_domain_id, ros_environment

    results = {"raw": [], "writer": []}
    for r in range(args.rounds):
        for way in results:
            domain, lock = acquire_domain_id()
            try:
                out = subprocess.run([sys.executable, __file__, "--ping", way, "--window", str(args.window)],
                                     env=ros_environment(domain), capture_output=True, text=True,
                                     timeout=args.window + 60)
            finally:
                lock.close()
            fields = out.stdout.split()
            if len(fields) != 5:
                print(f"{way}: no result\n{out.stdout}\n{out.stderr[-2000:]}")
                return 1
            n, wall, cpu, load = int(fields[1]), float(fields[2]), float(fields[3]), float(fields[4])
            results[way].append((wall / n * 1e6, cpu / n * 1e6, load))
            print(f"round {r + 1} {way:6s}: {wall / n * 1e6:7.0f} us per round trip, pinger CPU "
                  f"{cpu / n * 1e6:5.0f} us per round trip, load average {load:.2f}")
    for way, rows in results.items():
        print(f"{way:6s}: median {statistics.median(x[0] for x in rows):.0f} us per round trip, "
              f"{statistics.median(x[1] for x in rows):.0f} us CPU")
    pairs = list(zip(results["writer"], results["raw"]))
    print(f"writer / raw, median of the pair ratios: wall {statistics.median(w[0] / r[0] for w, r in pairs):.2f}, "
          f"CPU {statistics.median(w[1] / r[1] for w, r in pairs):.2f}; load average "
          f"{min(x[2] for rows in results.values() for x in rows):.2f}-"
          f"{max(x[2] for rows in results.values() for x in rows):.2f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
