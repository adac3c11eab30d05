"""CPU per received 1 kHz message: rclpy's executors against taking messages from a passive subscription.

A publisher process sends sensor_msgs/JointState at ``--rate`` Hz (reliable, as the simulator
does); a receiver process takes them for ``--window`` s, one way per run, and reports its own
CPU time (user + system, all threads: DDS included) per message:

* ``single``: ``SingleThreadedExecutor.spin_once`` with a raw subscription callback (the
  reference: rclpy's default executor);
* ``events``: ``rclpy.experimental.EventsExecutor`` (what the simulator and the controller use);
* ``passive``: a ``cea_arm_ros.polled`` subscription drained by a 10 ms timer (what the
  recorder, the planner and the demo use for the 1 kHz streams).

Ratios are against ``single`` measured in the same run. Each process on its own free
ROS_DOMAIN_ID, LOCALHOST discovery.

    source scripts/env.sh && python bench/bench_executors.py [--rate 1000] [--window 4]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

WAYS = ("single", "events", "passive")


def publish(rate: float) -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_executors_publisher")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, "bench_states", qos)
    msg = JointState(name=[f"joint{i}" for i in range(1, 7)], position=[0.1] * 6, velocity=[0.2] * 6, effort=[0.3] * 6)
    period, next_t = 1.0 / rate, time.monotonic()
    try:
        while rclpy.ok():
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            pub.publish(msg)
    except (KeyboardInterrupt, Exception):
        pass


def receive(way: str, window: float) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from cea_arm_ros.polled import passive_subscription, take_all

    rclpy.init()
    node = rclpy.create_node("bench_executors_receiver")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    count = [0]
    if way == "passive":
        sub = passive_subscription(node, JointState, "bench_states", qos, raw=True)
        node.create_timer(0.01, lambda: count.__setitem__(0, count[0] + len(take_all(sub))))
    else:
        node.create_subscription(JointState, "bench_states", lambda data: count.__setitem__(0, count[0] + 1), qos,
                                 raw=True)
    executor = EventsExecutor() if way == "events" else SingleThreadedExecutor()
    executor.add_node(node)
    start = time.monotonic()
    while count[0] == 0 and time.monotonic() - start < 30.0:  # matched and flowing
        executor.spin_once(timeout_sec=0.1)
    warm_end = time.monotonic() + 1.0
    while time.monotonic() < warm_end:
        executor.spin_once(timeout_sec=0.1)
    n0, r0, t0 = count[0], resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    while time.monotonic() - t0 < window:
        executor.spin_once(timeout_sec=0.1)
    r1, n1 = resource.getrusage(resource.RUSAGE_SELF), count[0]
    cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    return {"way": way, "messages": n1 - n0, "cpu": cpu, "wall": time.monotonic() - t0}


def run_way(way: str, rate: float, window: float) -> dict:
    from cea_arm_ros.processes import acquire_domain_id, ros_environment

    domain, lock = acquire_domain_id()
    env = ros_environment(domain)
    publisher = subprocess.Popen([sys.executable, __file__, "--publish", "--rate", str(rate)], env=env)
    try:
        done = subprocess.run([sys.executable, __file__, "--receive", way, "--window", str(window)], env=env,
                              capture_output=True, text=True, timeout=120)
    finally:
        publisher.terminate()
        publisher.wait(timeout=10)
        lock.close()
    if done.returncode != 0:
        sys.exit(f"receiver '{way}' failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="publish rate [Hz]")
    parser.add_argument("--window", type=float, default=4.0, help="measured receive window [s]")
    parser.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--receive", choices=WAYS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        return publish(args.rate)
    if args.receive:
        print(json.dumps(receive(args.receive, args.window)))
        return None
    rows = {}
    for way in WAYS:
        r = run_way(way, args.rate, args.window)
        r["us_per_message"] = r["cpu"] / max(r["messages"], 1) * 1e6
        rows[way] = r
        print(f"{way:8s}: {r['messages']} messages in {r['wall']:.2f} s, receiver CPU {r['cpu']:.2f} s "
              f"-> {r['us_per_message']:.1f} us per message", flush=True)
    ref = rows["single"]["us_per_message"]
    for way in WAYS[1:]:
        print(f"{way} / single: {rows[way]['us_per_message'] / ref:.2f}x CPU per message")
    return None


if __name__ == "__main__":
    main()
