"""Per-update compute time of the controller node, as a fraction of its 1 ms period (goal p99 <= 0.2).

Both control laws by default (``--law``): PD + gravity and computed torque, one node run each.

The node times each joint_states callback itself and logs, at shutdown, p50 / p99 / max
of (1) the update's compute time, from the callback's entry to both messages being
ready (parsing and reordering the state, trajectory sampling, G(q), the law, saturation,
building effort_commands and tracking_error), the number the goal is about, in wall
time (perf_counter: includes any time the process waited for a CPU) and (2) in the
thread's CPU time (thread_time: the work alone, independent of the machine's load), and
(3) the whole callback including the two publish calls (wall). This script starts the node, drives
it, stops it and prints both. Sources of states:

* ``--source sim`` (default): the simulator in lockstep, closed loop, the report's
  quintic sent as a joint_trajectory, then holding;
* ``--source robot``: the same with the controller and the simulator in one process
  (``cea_arm_bringup container controller sim``); ``--mode realtime`` paces the simulator by the wall clock
  (the goal on the callback, p99 <= 0.3 of the period, is a realtime one);
* ``--source feeder``: this process publishes the states itself (fixed q) and waits
  for each answer (no simulator; isolates the controller).

It also times, in this process, the same per-update arithmetic without ROS in a hot
loop (``TrajectorySampler.segment_at`` + the law's ``update``) for comparison: the
node's number is higher because each update runs with cold caches between messages,
on a machine shared with the simulator and the test processes.

Usage: source scripts/env.sh && python bench/bench_controller.py [--source sim|robot|feeder]
       [--mode lockstep|realtime] [--seconds S]
       [--law pd_gravity|computed_torque|both]
(uses $ROS_DOMAIN_ID if set, else a free test domain).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Duration, Time
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_control.trajectory_sampler import DesiredState, TrajectorySampler, validate_trajectory
from cea_arm_model.control_law import make_law
from cea_arm_model import load_params, quintic
from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros.processes import ProcessGroup, domain_id_from_environment, ros_environment
from cea_arm_ros.testing import TestNode

NS = 1_000_000_000
PERIOD = 1e-3
LINE = re.compile(r"(update compute time|update compute CPU time|update callback time \(compute \+ publishing\)) over (\d+) updates: p50 ([\d.]+) ms \(([\d.]+) of the 1 ms period\), "
                  r"p99 ([\d.]+) ms \(([\d.]+)\), max ([\d.]+) ms \(([\d.]+)\)")


def quintic_trajectory(sc, names) -> JointTrajectory:
    t = np.linspace(0.0, sc.t_f, 51)
    q, qd, qdd = quintic(sc.q_di, sc.q_df, sc.t_f, t)
    msg = JointTrajectory(joint_names=list(names))
    for k, tk in enumerate(t):
        t_ns = int(round(tk * NS))
        msg.points.append(JointTrajectoryPoint(
            positions=q[k].tolist(), velocities=qd[k].tolist(), accelerations=qdd[k].tolist(),
            time_from_start=Duration(sec=t_ns // NS, nanosec=t_ns % NS)))
    return msg


def in_process_reference(params, sc, law_name="pd_gravity", n=20000):
    """(p50, p99) [s] of the node's per-update arithmetic in this process, no ROS: state
    lists to an array, TrajectorySampler.segment_at, the law's update, three tolist()."""
    names = params.joint_names
    zeros = np.zeros((2, 6))
    pts = [dict(positions=p, velocities=v, accelerations=a) for p, v, a in zip([sc.q_di, sc.q_df], zeros, zeros)]
    traj = validate_trajectory(names, pts, [0.0, sc.t_f], names, params.q_min, params.q_max)
    sampler = TrajectorySampler(traj, 0, 0, DesiredState.hold(sc.q_di))
    gains = {"kp": np.full(6, 1e3), "kd": np.full(6, 10.0), "computed_torque_kp": np.full(6, 1e3),
             "computed_torque_kd": np.full(6, 60.0), "torque_limits": params.torque_limit}
    law = make_law(law_name, params, gains)
    position, velocity = list(sc.q_di), [0.0] * 6
    out = np.zeros((4, 6))
    d = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter_ns()
        state = np.array((position, velocity), dtype=float)
        coeffs, t_segment = sampler.segment_at((k % 500) * 1_000_000)
        law.update(state, coeffs, t_segment, out)
        out[0].tolist(), out[1].tolist(), out[2].tolist()
        d[k] = time.perf_counter_ns() - t0
    return np.percentile(d * 1e-9, [50, 99])


def run_sim(group, probe, sc, names, seconds, law, *, robot: bool = False, mode: str = "lockstep"):
    """The loop with the simulator in ``mode``: two processes, or one (``robot``: cea_arm_bringup
    container controller sim). The process whose log holds the controller's timing lines."""
    errors = []
    probe.node.create_subscription(JointState, "tracking_error", lambda m: errors.append(m.header.stamp), 1000)
    pub = probe.node.create_publisher(JointTrajectory, "joint_trajectory", 10)
    if robot:
        ctl = group.start("cea_arm_bringup", "container", ["controller", "sim", "--ros-args", "-p", f"mode:={mode}",
                                                       "-p", f"cea_arm_controller:law:={law}"])
    else:
        group.start("cea_arm_sim", "sim", ["--ros-args", "-p", f"mode:={mode}"])
        ctl = group.start("cea_arm_control", "controller", ["--ros-args", "-p", "use_sim_time:=true",
                                                            "-p", f"law:={law}", "-p", f"mode:={mode}"])
    if not probe.spin_until(lambda: pub.get_subscription_count() > 0 and len(errors) > 100, 60.0):
        raise RuntimeError("the loop did not start within 60 s")
    pub.publish(quintic_trajectory(sc, names))
    t_wall = time.monotonic()
    n0 = len(errors)
    probe.spin_until(lambda: (errors[-1].sec * NS + errors[-1].nanosec) - (errors[n0].sec * NS + errors[n0].nanosec)
                     >= seconds * NS if len(errors) > n0 else False, 10 * seconds + 30)
    wall = time.monotonic() - t_wall
    print(f"closed loop (sim {mode}{', one process' if robot else ''}): {len(errors) - n0} updates in {wall:.2f} s wall")
    return ctl


def run_feeder(group, probe, sc, names, seconds, law):
    answers = set()
    probe.node.create_subscription(
        JointState, "effort_commands", lambda m: answers.add(m.header.stamp.sec * NS + m.header.stamp.nanosec), 1000)
    pub = probe.node.create_publisher(JointState, "joint_states", 10)
    ctl = group.start("cea_arm_control", "controller", ["--ros-args", "-p", f"law:={law}"])
    msg = JointState(name=list(names), position=list(sc.q_di), velocity=[0.0] * 6)
    if not probe.spin_until(lambda: pub.get_subscription_count() > 0, 60.0):
        raise RuntimeError("controller did not subscribe within 60 s")
    n = int(seconds / PERIOD)
    t_wall = time.monotonic()
    for k in range(n):
        t_ns = k * 1_000_000
        msg.header.stamp = Time(sec=t_ns // NS, nanosec=t_ns % NS)
        pub.publish(msg)
        probe.spin_until(lambda: t_ns in answers, 1.0)
    wall = time.monotonic() - t_wall
    print(f"feeder lockstep: {len(answers)} of {n} states answered in {wall:.2f} s wall")
    return ctl


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", choices=("sim", "robot", "feeder"), default="sim",
                    help="sim: simulator and controller as two processes; robot: as one (cea_arm_bringup container controller sim)")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                    help="the simulator's mode with --source sim or robot")
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds to run (default 5)")
    ap.add_argument("--law", choices=("pd_gravity", "computed_torque", "both"), default="both",
                    help="the controller's law (default: both, one run each)")
    args = ap.parse_args(argv)
    params, sc = load_params(), load_report_scenario()
    laws = ("pd_gravity", "computed_torque") if args.law == "both" else (args.law,)
    p99_of = {}
    for law in laws:
        print(f"--- law {law}")
        print(f"machine load average (1 min) before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        domain, lock = domain_id_from_environment()
        probe = TestNode(domain, "bench_controller_probe")
        log_dir = Path(tempfile.mkdtemp(prefix="bench_controller_"))
        try:
            with ProcessGroup(env=ros_environment(domain), log_dir=log_dir) as group:
                if args.source == "feeder":
                    ctl = run_feeder(group, probe, sc, params.joint_names, args.seconds, law)
                else:
                    ctl = run_sim(group, probe, sc, params.joint_names, args.seconds, law,
                                  robot=args.source == "robot", mode=args.mode)
                group.stop(ctl, timeout=10.0)
                text = ctl.log_text()
        finally:
            probe.close()
            if lock is not None:
                lock.close()
        found = LINE.findall(text)
        if len(found) != 3:
            print("no timing lines in the controller's log:\n" + text[-3000:])
            return 1
        for what, count, p50, f50, p99, f99, mx, fmax in found:
            print(f"controller node ({law}), {what}, over {count} updates ({args.source}):")
            print(f"  p50 = {float(p50) * 1e3:.1f} us = {float(f50):.3f} of the 1 ms period")
            bound = 0.2 if what.startswith("update compute") else 0.3   # the callback's: in realtime
            goal = f"   (goal <= {bound:g}: {'met' if float(f99) <= bound else 'NOT met'})"
            print(f"  p99 = {float(p99) * 1e3:.1f} us = {float(f99):.3f} of the 1 ms period{goal}")
            print(f"  max = {float(mx) * 1e3:.1f} us = {float(fmax):.3f} of the 1 ms period")
            p99_of[(law, what)] = float(f99)
        r50, r99 = in_process_reference(params, sc, law)
        print(f"same arithmetic ({law}) in this process without ROS, hot loop: p50 = {r50 * 1e6:.1f} us "
              f"({r50 / PERIOD:.3f}), p99 = {r99 * 1e6:.1f} us ({r99 / PERIOD:.3f})")
        print(f"machine load average (1 min) after the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if len(laws) == 2:
        for what in ("update compute time", "update compute CPU time"):
            a, b = p99_of[("pd_gravity", what)], p99_of[("computed_torque", what)]
            print(f"{what}, p99 computed_torque / pd_gravity = {b / a:.2f} (same machine, consecutive runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
