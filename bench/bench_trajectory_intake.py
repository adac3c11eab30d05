"""Does a long trajectory arriving delay the controller's answers? Largest gap in effort_commands.

Each trajectory arrives twice per round: on the ``joint_trajectory`` topic and as a goal of
the controller's ``~/follow_joint_trajectory`` action (sent by an rclpy ActionClient of
this process, each goal preempting the previous one); for each size it also prints the
action's largest gap as a ratio to the topic's (goal: at most 1.5x). The topic's messages are
serialized beforehand, but an ActionClient converts and serializes each goal when it sends it
(for 100,000 points about a second of CPU): that is done on a thread at niceness 19, so this
process's own work does not take the CPU from the simulator and the controller.

Runs ``sim`` (``--mode realtime``, ``lockstep`` or both, one after the other) and
``controller`` as processes; this process records the DDS source timestamp (the
controller's wall clock when it published) of every ``effort_commands`` message from a
polled subscription, and publishes valid ``joint_trajectory`` messages of 10, 1,471 (the
report's Cartesian line), 10,000 and 100,000 points (a quintic q_di <-> q_df over
``--duration`` s, positions, velocities and accelerations; serialized once before the
runs). For each size it takes the largest gap between two consecutive commands in the
``--window`` s after publishing, and prints it as a ratio to the largest gap in a window
of the same length with no trajectory arriving (goal: at most 1.5x). The windows come in
``--repeats`` rounds (none arriving, then each size), and each number is the median over
the rounds: on a loaded machine one window's largest gap is mostly the load's (the
spread of the rounds with none arriving is printed too). It also prints the 99th
percentile of the gaps and how long the controller took to read, check and build each
trajectory (its ``accepted trajectory`` log line), and in lockstep where the largest gap
went (median over the rounds): the simulator's part (a command published -> the next state
published) and the controller's (that state published -> its command published), from the
source timestamps of ``joint_states`` and ``tracking_error`` too.

Usage: source scripts/env.sh && python bench/bench_trajectory_intake.py [--mode realtime|lockstep|both]
[--window S] [--repeats N] [--duration S]   (uses $ROS_DOMAIN_ID if set, else a free test domain)
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import threading
import time

import numpy as np
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionClient
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_model import load_params, quintic
from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros import qos
from cea_arm_ros.messages import duration_from_ns, serialized_stamp_ns
from cea_arm_ros.polled import passive_subscription, take_all
from cea_arm_ros.testing import TestNode

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from sim_processes import bench_processes  # noqa: E402
from timing import load_line  # noqa: E402

SIZES = (10, 1471, 10_000, 100_000)
GOAL = 1.5
ACCEPTED = re.compile(r"accepted trajectory: (\d+) points? .* built in ([\d.]+) ms")
GOAL_ACCEPTED = re.compile(r"accepted goal \S+ \(\w+\): (\d+) points? .* checked in ([\d.]+) ms")


def trajectory_message(names, q_start, q_goal, n_points: int, duration: float) -> JointTrajectory:
    """A JointTrajectory: the rest-to-rest quintic q_start -> q_goal in ``duration`` s, ``n_points``."""
    t_ns = np.round(np.linspace(0.0, duration, n_points) * 1e9).astype(np.int64)
    q, qd, qdd = quintic(q_start, q_goal, duration, t_ns / 1e9)
    msg = JointTrajectory(joint_names=list(names))
    msg.points = [JointTrajectoryPoint(positions=q[k].tolist(), velocities=qd[k].tolist(),
                                       accelerations=qdd[k].tolist(), time_from_start=duration_from_ns(int(t_ns[k])))
                  for k in range(n_points)]
    return msg


def trajectory_bytes(names, q_start, q_goal, n_points: int, duration: float) -> bytes:
    """``trajectory_message`` serialized."""
    return serialize_message(trajectory_message(names, q_start, q_goal, n_points, duration))


class CommandGaps:
    """Source timestamps [ns] (the publisher's wall clock) of the controller's effort_commands
    and of the simulator's joint_states, with their header stamps, from polled raw subscriptions."""

    def __init__(self, probe: TestNode, split: bool):
        """``split``: also follow joint_states and tracking_error (for ``split_of_largest_gap``)."""
        self.sub = passive_subscription(probe.node, JointState, "effort_commands",
                                        qos.with_depth(qos.EFFORT_COMMANDS, 20000), raw=True)
        self.others = [passive_subscription(probe.node, JointState, topic, qos.with_depth(profile, 20000), raw=True)
                       for topic, profile in (("joint_states", qos.JOINT_STATES),
                                              ("tracking_error", qos.TRACKING_ERROR))] if split else []
        self.stamps: list = []
        self.command_at: dict = {}  # header stamp [ns] -> source timestamp [ns]
        self.state_at: dict = {}
        self.error_at: dict = {}

    def drain(self) -> None:
        for data, info in take_all(self.sub):
            self.stamps.append(info["source_timestamp"])
            self.command_at[serialized_stamp_ns(data)] = info["source_timestamp"]
        for sub, at in zip(self.others, (self.state_at, self.error_at)):
            for data, info in take_all(sub):
                at.setdefault(serialized_stamp_ns(data), info["source_timestamp"])

    def largest_gap(self, t0_ns: int, t1_ns: int) -> tuple[float, float, int]:
        """(largest gap, 99th percentile gap [s] between consecutive commands published in
        [t0, t1] (wall, ns), their count)."""
        s = np.asarray(self.stamps, dtype=np.int64)
        s = np.sort(s[(s >= t0_ns) & (s <= t1_ns)])
        if s.size < 2:
            return float("inf"), float("inf"), int(s.size)
        d = np.diff(s) * 1e-9
        return float(d.max()), float(np.percentile(d, 99)), int(s.size)

    def split_of_largest_gap(self, t0_ns: int, t1_ns: int) -> tuple[float, float, float] | None:
        """Lockstep: the largest gap between two commands published in [t0, t1], split into
        (simulator: first command published -> the next state published, controller: that
        state published -> its command published) [s], and the first command's publish call
        (its source timestamp -> the tracking_error's published after it) [s]; None where a
        message is missing."""
        pairs = sorted((src, stamp) for stamp, src in self.command_at.items() if t0_ns <= src <= t1_ns)
        if len(pairs) < 2:
            return None
        k = int(np.argmax(np.diff([src for src, _ in pairs])))
        (first, _), (second, stamp) = pairs[k], pairs[k + 1]
        state, error = self.state_at.get(stamp), self.error_at.get(pairs[k][1])
        if state is None or error is None:
            return None
        return (state - first) * 1e-9, (second - state) * 1e-9, (error - first) * 1e-9


def watch(probe, gaps: CommandGaps, seconds: float) -> tuple[float, float, int, tuple | None]:
    """Drain for ``seconds`` of wall time; the largest gap in that window (and its split)."""
    t0 = time.time_ns()
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.01)
        gaps.drain()
    gaps.drain()
    t1 = time.time_ns()
    return (*gaps.largest_gap(t0, t1), gaps.split_of_largest_gap(t0, t1))


def send_goal_niced(client, goal) -> threading.Thread:
    """``client.send_goal_async(goal)`` on a new thread at niceness 19 (its response is not
    awaited: the next goal preempts this one)."""
    def send():
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
        except (AttributeError, OSError):
            pass
        client.send_goal_async(goal)
    thread = threading.Thread(target=send, name="send_goal", daemon=True)
    thread.start()
    return thread


def run_mode(mode: str, messages: dict, goals: dict, window: float, repeats: int) -> dict:
    """{size (0 = none arriving; negative: the size sent as an action goal): [(largest gap [s],
    p99 gap [s], commands, intake [ms] or None, (simulator, controller) share of the largest gap
    [s] or None) per round]}."""
    rows: dict = {0: [], **{n: [] for n in messages}, **{-n: [] for n in goals}}
    with bench_processes(f"bench_trajectory_intake_{mode}") as (domain, group):
        probe = TestNode(domain, "bench_trajectory_intake_probe")
        try:
            gaps = CommandGaps(probe, split=mode == "lockstep")
            pub = probe.node.create_publisher(JointTrajectory, "joint_trajectory", qos.JOINT_TRAJECTORY)
            client = ActionClient(probe.node, FollowJointTrajectory, "/cea_arm_controller/follow_joint_trajectory")
            ctl = group.start("cea_arm_control", "controller", [])
            group.start("cea_arm_sim", "sim", ["--ros-args", "-p", f"mode:={mode}"])
            deadline = time.monotonic() + 90.0
            while time.monotonic() < deadline and (len(gaps.stamps) < 2000 or pub.get_subscription_count() < 1):
                time.sleep(0.05)
                gaps.drain()
            if len(gaps.stamps) < 2000 or not client.wait_for_server(timeout_sec=10.0):
                raise RuntimeError(f"{mode}: the loop or the action did not start within 90 s")
            k = 0
            for _ in range(repeats):
                gap, p99, n, split = watch(probe, gaps, window)
                rows[0].append((gap, p99, n, None, split))
                for n_points, data in messages.items():
                    pub.publish(data[k % 2])  # alternate directions: each starts where the previous ended
                    k += 1
                    gap, p99, n, split = watch(probe, gaps, window)
                    built = [float(ms) for count, ms in ACCEPTED.findall(ctl.log_text()) if int(count) == n_points]
                    rows[n_points].append((gap, p99, n, built[-1] if built else None, split))
                for n_points, goal in goals.items():
                    sender = send_goal_niced(client, goal[k % 2])
                    k += 1
                    gap, p99, n, split = watch(probe, gaps, window)
                    sender.join()
                    built = [float(ms) for count, ms in GOAL_ACCEPTED.findall(ctl.log_text()) if int(count) == n_points]
                    rows[-n_points].append((gap, p99, n, built[-1] if built else None, split))
        finally:
            probe.close()
    return rows


def _split(mode: str, rounds: list) -> str:
    """Lockstep: the medians over ``rounds`` of the largest gap's two parts (printed text)."""
    splits = [r[4] for r in rounds if r[4] is not None]
    if mode != "lockstep" or not splits:
        return ""
    sim, ctl, call = np.median(np.asarray(splits), axis=0) * 1e3
    return (f"; largest gap = simulator {sim:.2f} ms (command -> next state) + controller {ctl:.2f} ms "
            f"(state -> command); the first command's publish call {call:.2f} ms")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("realtime", "lockstep", "both"), default="both")
    ap.add_argument("--window", type=float, default=1.5, help="wall time [s] watched per trajectory (default 1.5)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds of windows, medians taken (default 3)")
    ap.add_argument("--duration", type=float, default=1.0, help="each trajectory's duration [s] (default 1)")
    args = ap.parse_args(argv)
    params, sc = load_params(), load_report_scenario()
    t0 = time.monotonic()
    # Two of each size, alternating the direction: each starts where the previous one ended.
    messages = {n: (trajectory_bytes(params.joint_names, sc.q_di, sc.q_df, n, args.duration),
                    trajectory_bytes(params.joint_names, sc.q_df, sc.q_di, n, args.duration)) for n in SIZES}
    goals = {n: tuple(FollowJointTrajectory.Goal(trajectory=trajectory_message(params.joint_names, a, b, n, args.duration))
                      for a, b in ((sc.q_di, sc.q_df), (sc.q_df, sc.q_di))) for n in SIZES}
    print(f"trajectories serialized in {time.monotonic() - t0:.1f} s: "
          + ", ".join(f"{n} points {len(m[0]) / 1e6:.2f} MB" for n, m in messages.items()))
    modes = ("realtime", "lockstep") if args.mode == "both" else (args.mode,)
    failed = False
    for mode in modes:
        rows = run_mode(mode, messages, goals, args.window, args.repeats)
        base_rounds = [r[0] for r in rows[0]]
        base = float(np.median(base_rounds))
        print(f"{mode}: no trajectory arriving: largest effort_commands gap, median of {args.repeats} windows of "
              f"{args.window:g} s: {base * 1e3:.2f} ms (rounds: {', '.join(f'{g * 1e3:.1f}' for g in base_rounds)} ms; "
              f"p99 {np.median([r[1] for r in rows[0]]) * 1e3:.2f} ms){_split(mode, rows[0])}")
        for key in (*messages, *(-n for n in goals)):
            rounds = rows[key]
            gap = float(np.median([r[0] for r in rounds]))
            ratio = gap / base
            failed |= not ratio <= GOAL
            built = [r[3] for r in rounds if r[3] is not None]
            took = (f"read, checked and built in {np.median(built):.1f} ms (median)" if built
                    else "no 'accepted' line")
            how = "topic " if key > 0 else "action"
            vs_topic = ""
            if key < 0:
                topic_gap = float(np.median([r[0] for r in rows[-key]]))
                failed |= not gap <= GOAL * topic_gap
                vs_topic = f", action / topic {gap / topic_gap:4.2f}x (goal <= {GOAL}x)"
            print(f"{mode}: {abs(key):6d} points arriving ({how}): largest gap {gap * 1e3:7.2f} ms, ratio {ratio:5.2f}x "
                  f"(goal <= {GOAL}x){vs_topic} (rounds: {', '.join(f'{r[0] * 1e3:.1f}' for r in rounds)} ms), "
                  f"p99 {np.median([r[1] for r in rounds]) * 1e3:.2f} ms; controller: {took}{_split(mode, rounds)}")
    print(load_line())
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
