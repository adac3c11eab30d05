"""Does a long trajectory arriving delay the controller's answers? Largest gap in effort_commands.

Runs ``sim`` (``--mode realtime``, ``lockstep`` or both, one after the other) and
``controller`` as processes; this process records the DDS source timestamp (the
controller's wall clock when it published) of every ``effort_commands`` message from a
polled subscription, and publishes valid ``joint_trajectory`` messages of 10, 1,471 (the
report's Cartesian line), 10,000 and 100,000 points (a quintic q_di <-> q_df over
``--duration`` s, positions, velocities and accelerations; serialized once before the
runs). For each size it takes the largest gap between two consecutive commands in the
``--window`` s after publishing, and prints it as a ratio to the largest gap in a window
of the same length with no trajectory arriving, measured first in the same run
(goal: at most 1.5x); a second window with none arriving, measured last, shows how much
the machine's load alone moves that number. It also prints the 99th percentile of the
gaps and how long the controller took to read, check and build each trajectory (its
``accepted trajectory`` log line).

Usage: source scripts/env.sh && python bench/bench_trajectory_intake.py [--mode realtime|lockstep|both]
[--window S] [--duration S]   (uses $ROS_DOMAIN_ID if set, else a free test domain)
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time

import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_model import load_params, quintic
from cea_arm_model.scenario import load_report_scenario
from cea_arm_ros import qos
from cea_arm_ros.messages import duration_from_ns
from cea_arm_ros.polled import passive_subscription, take_all
from cea_arm_ros.testing import TestNode

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim_processes import bench_processes  # noqa: E402

SIZES = (10, 1471, 10_000, 100_000)
GOAL = 1.5
ACCEPTED = re.compile(r"accepted trajectory: (\d+) points? .* built in ([\d.]+) ms")


def trajectory_bytes(names, q_start, q_goal, n_points: int, duration: float) -> bytes:
    """A serialized JointTrajectory: the rest-to-rest quintic q_start -> q_goal in ``duration`` s, ``n_points``."""
    t_ns = np.round(np.linspace(0.0, duration, n_points) * 1e9).astype(np.int64)
    q, qd, qdd = quintic(q_start, q_goal, duration, t_ns / 1e9)
    msg = JointTrajectory(joint_names=list(names))
    msg.points = [JointTrajectoryPoint(positions=q[k].tolist(), velocities=qd[k].tolist(),
                                       accelerations=qdd[k].tolist(), time_from_start=duration_from_ns(int(t_ns[k])))
                  for k in range(n_points)]
    return serialize_message(msg)


class CommandGaps:
    """Source timestamps [ns] of the controller's effort_commands, taken from a polled raw subscription."""

    def __init__(self, probe: TestNode):
        self.sub = passive_subscription(probe.node, JointState, "effort_commands",
                                        qos.with_depth(qos.EFFORT_COMMANDS, 20000), raw=True)
        self.stamps: list = []

    def drain(self) -> None:
        self.stamps.extend(info["source_timestamp"] for _, info in take_all(self.sub))

    def largest_gap(self, t0_ns: int, t1_ns: int) -> tuple[float, float, int]:
        """(largest gap, 99th percentile gap [s] between consecutive commands published in
        [t0, t1] (wall, ns), their count)."""
        s = np.asarray(self.stamps, dtype=np.int64)
        s = np.sort(s[(s >= t0_ns) & (s <= t1_ns)])
        if s.size < 2:
            return float("inf"), float("inf"), int(s.size)
        d = np.diff(s) * 1e-9
        return float(d.max()), float(np.percentile(d, 99)), int(s.size)


def watch(probe, gaps: CommandGaps, seconds: float) -> tuple[float, float, int]:
    """Drain for ``seconds`` of wall time; the largest gap in that window."""
    t0 = time.time_ns()
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.01)
        gaps.drain()
    gaps.drain()
    return gaps.largest_gap(t0, time.time_ns())


def run_mode(mode: str, messages: dict, window: float) -> list:
    rows = []
    with bench_processes(f"bench_trajectory_intake_{mode}") as (domain, group):
        probe = TestNode(domain, "bench_trajectory_intake_probe")
        try:
            gaps = CommandGaps(probe)
            pub = probe.node.create_publisher(JointTrajectory, "joint_trajectory", qos.JOINT_TRAJECTORY)
            ctl = group.start("cea_arm_control", "controller", [])
            group.start("cea_arm_sim", "sim", ["--ros-args", "-p", f"mode:={mode}"])
            deadline = time.monotonic() + 90.0
            while time.monotonic() < deadline and (len(gaps.stamps) < 2000 or pub.get_subscription_count() < 1):
                time.sleep(0.05)
                gaps.drain()
            if len(gaps.stamps) < 2000:
                raise RuntimeError(f"{mode}: the loop did not start within 90 s")
            rows.append((0, *watch(probe, gaps, window), None))
            for k, (n_points, data) in enumerate(messages.items()):
                pub.publish(data[k % 2])
                gap, p99, n = watch(probe, gaps, window)
                built = [float(ms) for count, ms in ACCEPTED.findall(ctl.log_text()) if int(count) == n_points]
                rows.append((n_points, gap, p99, n, built[-1] if built else None))
            rows.append((0, *watch(probe, gaps, window), None))
        finally:
            probe.close()
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("realtime", "lockstep", "both"), default="both")
    ap.add_argument("--window", type=float, default=3.0, help="wall time [s] watched per trajectory (default 3)")
    ap.add_argument("--duration", type=float, default=2.0, help="each trajectory's duration [s] (default 2)")
    args = ap.parse_args(argv)
    params, sc = load_params(), load_report_scenario()
    t0 = time.monotonic()
    # Two of each size, alternating the direction: each starts where the previous one ended.
    messages = {n: (trajectory_bytes(params.joint_names, sc.q_di, sc.q_df, n, args.duration),
                    trajectory_bytes(params.joint_names, sc.q_df, sc.q_di, n, args.duration)) for n in SIZES}
    print(f"trajectories serialized in {time.monotonic() - t0:.1f} s: "
          + ", ".join(f"{n} points {len(m[0]) / 1e6:.2f} MB" for n, m in messages.items()))
    modes = ("realtime", "lockstep") if args.mode == "both" else (args.mode,)
    failed = False
    for mode in modes:
        rows = run_mode(mode, messages, args.window)
        base = rows[0][1]
        print(f"{mode}: no trajectory arriving: largest effort_commands gap {base * 1e3:.2f} ms, "
              f"p99 {rows[0][2] * 1e3:.2f} ms ({rows[0][3]} commands in {args.window:g} s)")
        for n_points, gap, p99, n, built in rows[1:-1]:
            ratio = gap / base
            failed |= not ratio <= GOAL
            took = f"read, checked and built in {built:.1f} ms" if built is not None else "no 'accepted' line"
            print(f"{mode}: {n_points:6d} points arriving: largest gap {gap * 1e3:7.2f} ms, ratio {ratio:5.2f}x "
                  f"(goal <= {GOAL}x), p99 {p99 * 1e3:.2f} ms, {n} commands; controller: {took}")
        print(f"{mode}: none arriving again, at the end: largest gap {rows[-1][1] * 1e3:.2f} ms "
              f"(ratio {rows[-1][1] / base:.2f}x: the load alone), p99 {rows[-1][2] * 1e3:.2f} ms")
        ref = max(base, rows[-1][1])
        print(f"{mode}: against the larger of the two windows with none arriving ({ref * 1e3:.2f} ms): "
              + ", ".join(f"{n_points} points {gap / ref:.2f}x" for n_points, gap, _, _, _ in rows[1:-1]))
    print(f"machine load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
