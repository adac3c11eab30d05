"""How long can the controller's trajectory intake keep another thread of its process waiting?

In one process (no ROS traffic): a probe thread sleeps 0.5 ms again and again and records
how late it wakes, while the main thread runs the intake's stages on a serialized
100,000-point trajectory (the controller's path: ``cea_arm_ros.trajectory_cdr`` decode,
``trajectory_sampler.validate_arrays`` with its ``stack_fields``, then freeing it all), with the controller's GIL switch interval. A stage that held the GIL for long
would show as a late wake-up of the probe (which needs the GIL to record it). Printed per
stage: its wall time and the probe's worst lateness during it, against the worst lateness
while the main thread sleeps (the machine's own noise, same run).

The ``~/follow_joint_trajectory`` action's extra stage comes first: the same trajectory as a
serialized FollowJointTrajectory goal request, made a ``TakenGoal`` as the action server
does after rcl's take (``cea_arm_ros.trajectory_goal.GoalTaker.decode``: rmw's
deserialization into the C message, the trajectory serialized again, the rest converted to
Python, the C message freed); the decode, validate and free stages follow on its CDR
bytes. For comparison, once, rclpy's own conversion of that request into Python objects
(what rclpy's ActionServer does; ``--rclpy``, it takes about 20 s).

Usage: source scripts/env.sh && python bench/bench_intake_gil.py [POINTS] [--repeats N] [--rclpy]
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time

import numpy as np
from control_msgs.action import FollowJointTrajectory
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory

from cea_arm_control.controller_node import SWITCH_INTERVAL
from cea_arm_control.trajectory_sampler import validate_arrays
from cea_arm_model import load_params
from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros.trajectory_cdr import decode_joint_trajectory
from cea_arm_ros.trajectory_goal import GoalTaker

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_trajectory_intake import trajectory_bytes  # noqa: E402
from timing import load_line  # noqa: E402

PROBE_SLEEP = 5e-4  # [s]


class LatenessProbe:
    """A thread that sleeps PROBE_SLEEP in a loop; ``lateness`` [s] of each wake-up."""

    def __init__(self):
        self.lateness: list = []
        self._running = True
        self._thread = threading.Thread(target=self._run, name="probe", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while self._running:
            t = time.perf_counter()
            time.sleep(PROBE_SLEEP)
            self.lateness.append(time.perf_counter() - t - PROBE_SLEEP)

    def worst_during(self, fn):
        """(fn's result, its wall time [s], the worst lateness [s] while it ran)."""
        n = len(self.lateness)
        t = time.perf_counter()
        result = fn()
        took = time.perf_counter() - t
        time.sleep(2 * PROBE_SLEEP)  # the wake-up that was due during fn is recorded
        return result, took, max(self.lateness[n:], default=0.0)

    def close(self) -> None:
        self._running = False
        self._thread.join()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", nargs="?", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rclpy", action="store_true", help="also time rclpy's conversion of the goal request")
    args = ap.parse_args(argv)
    sys.setswitchinterval(SWITCH_INTERVAL)
    params, sc = load_params(), load_report_scenario()
    data = np.frombuffer(trajectory_bytes(params.joint_names, sc.q_di, sc.q_df, args.points, 1.0), dtype=np.uint8)
    request = FollowJointTrajectory.Impl.SendGoalService.Request()
    request.goal.trajectory = deserialize_message(data.tobytes(), JointTrajectory)
    request_data = serialize_message(request)
    del request
    taker = GoalTaker(FollowJointTrajectory)
    print(f"{args.points} points, {data.size / 1e6:.2f} MB serialized; probe sleeps {PROBE_SLEEP * 1e3:g} ms, "
          f"GIL switch interval {SWITCH_INTERVAL * 1e3:g} ms")
    probe = LatenessProbe()
    try:
        _, _, idle = probe.worst_during(lambda: time.sleep(1.0))
        print(f"main thread asleep 1 s: worst probe lateness {idle * 1e3:.2f} ms")
        if args.rclpy:
            _, took, worst = probe.worst_during(
                lambda: deserialize_message(request_data, FollowJointTrajectory.Impl.SendGoalService.Request))
            print(f"rclpy's conversion of the goal request: {took * 1e3:.1f} ms (worst lateness {worst * 1e3:.2f} ms)")
        for k in range(args.repeats):
            held: dict = {}  # what the intake builds, freed in the last stage
            taken, t_take, w_take = probe.worst_during(lambda: taker.decode(request_data, 2 * args.points))
            assert taken.trajectory_cdr.size == data.size  # the same trajectory (padding bytes may differ)
            held["msg"], t_decode, w_decode = probe.worst_during(
                lambda: decode_joint_trajectory(taken.trajectory_cdr, max_points=2 * args.points))
            held["traj"], t_valid, w_valid = probe.worst_during(lambda: validate_arrays(
                held["msg"].joint_names, held["msg"].times_ns / 1e9, held["msg"].fields["positions"],
                held["msg"].fields["velocities"], held["msg"].fields["accelerations"], list(params.joint_names),
                params.q_min, params.q_max))
            _, t_free, w_free = probe.worst_during(held.clear)
            print(f"round {k + 1}: " + ", ".join(
                f"{name} {t * 1e3:.1f} ms (worst lateness {w * 1e3:.2f} ms)"
                for name, t, w in (("action goal request -> CDR", t_take, w_take), ("decode", t_decode, w_decode),
                                   ("validate and stack", t_valid, w_valid),
                                   ("free", t_free, w_free))))
    finally:
        probe.close()
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
