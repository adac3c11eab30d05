"""Rounds of "start the stack in a random order, send a goal at once": each plan is executed or refused.

    python plan_rounds.py --rounds N --seed S --log-dir DIR [--command-interface action|topic]
                          [--robot-prefix CMD] [--workstation-prefix CMD]

Run by test_plan_reaches_controller.py, on one host or inside the workstation of two
(``--robot-prefix 'ip netns exec <robot namespace>'`` in front of the simulator's and the
controller's commands). Round 1 starts the simulator (lockstep), the controller, the planner
and this node's own ``joint_trajectory`` reader in a random order (a random gap of up to
``MAX_GAP`` s between two starts); each later round stops a random part of them (never the
simulator without the controller: the controller's time is the simulator's, which restarts
at 0) and starts it again in a random order, the simulator where the arm was. The goal goes
out the moment the planner's ``joint_goal`` subscription matches this node's writer: a
small joint move away from where the arm is; refused because the planner has no
joint_states yet (nothing planned, nothing sent), it is sent again at once. The planner sends
its plans as ``--command-interface`` says: goals of the controller's follow_joint_trajectory
action, or on ``joint_trajectory`` (its parameter ``command_interface``); the round's answer is
the first status that is not a goal's result (a result of the previous round's goal may come
after). Each round is then one of

* ``executed``: OK, and joint_states come within ``SETTLED`` rad of the goal;
* ``error``: ERROR (the planner's reason, e.g. no controller within controller_wait);
* ``lost``: OK, but the arm has not reached the goal ``SETTLE_TIME`` of simulated time
  after the plan's end (the plan never reached the controller).

Prints a line per round and, last, ``RESULT {json}`` with the counts. Exit 0 once every
round was judged, 1 with the reason if one could not be (e.g. no status within
``STATUS_TIMEOUT``).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shlex
import signal
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_ros.controller_names import NODE_NAME as CONTROLLER, trajectory_reader
from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros import qos
from cea_arm_ros.diagnostics import status_values
from cea_arm_ros.messages import duration_from_seconds, to_seconds
from cea_arm_ros.polled import passive_subscription, take_newest
from cea_arm_ros.processes import ProcessGroup, resolve_executable

PROCESSES = ("sim", "controller", "planner")
READER = "reader"
#: Largest wall time [s] between two starts of a round.
MAX_GAP = 0.5
#: The two goals: the report's initial configuration moved by +- this on every joint [rad].
STEP = 0.05
#: Largest distance [rad] of any joint to the goal for the arm to count as there.
SETTLED = 1e-3
#: Simulated time [s] after the plan's end by which an executed plan has settled.
SETTLE_TIME = 2.0
#: Wall time [s] for the planner's answer (it may wait controller_wait twice, 5 s each by default).
STATUS_TIMEOUT = 40.0
#: Wall time [s] for anything else a round waits for (processes up or gone, the simulated time).
TIMEOUT = 90.0


def answers(statuses) -> list:
    """The statuses that answer a goal (accepted, sent, refused), not the results of accepted goals."""
    return [s for s in statuses if status_values(s).get("phase") != "result"]


class Rounds:
    def __init__(self, args):
        self.rng = random.Random(args.seed)
        self.group = ProcessGroup(env=dict(os.environ), log_dir=Path(args.log_dir))
        self.prefix = {"sim": shlex.split(args.robot_prefix), "controller": shlex.split(args.robot_prefix),
                       "planner": shlex.split(args.workstation_prefix)}
        self.command_interface = args.command_interface
        self.node = rclpy.create_node("plan_rounds")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.goal_pub = self.node.create_publisher(JointTrajectoryPoint, "joint_goal", qos.JOINT_GOAL)
        self.statuses: list = []
        self.node.create_subscription(DiagnosticStatus, "planner_status", self.statuses.append, qos.PLANNER_STATUS)
        self.states = passive_subscription(self.node, JointState, "joint_states", qos.JOINT_STATES_POLLED)
        self.reader = None
        self.received = 0  # plans this node's own reader got
        self.procs: dict = {}
        q0 = load_report_scenario().q_di
        self.goals = (q0 + STEP, q0 - STEP)
        self.q_last = np.asarray(q0, dtype=float)  # where the arm is (the simulator's start at first)
        self.t_last = 0.0

    # ----- ROS side -------------------------------------------------------------------
    def spin_until(self, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise RuntimeError(f"timed out after {timeout:.0f} s waiting for {what}")
            dead = [name for name, proc in self.procs.items() if not proc.running]
            if dead:
                raise RuntimeError(f"processes exited: {dead} (logs in {self.group.log_dir})")
            self.executor.spin_once(timeout_sec=0.01)

    def refresh_state(self) -> bool:
        """Take the newest joint_states, if one came: where the arm is, and when."""
        msg = take_newest(self.states)
        if msg is None:
            return False
        self.q_last = np.array([msg.position[msg.name.index(f"joint{k}")] for k in range(1, 7)])
        self.t_last = to_seconds(msg.header.stamp)
        return True

    def readers(self) -> set:
        return {i.node_name for i in self.node.get_subscriptions_info_by_topic("/joint_trajectory")}

    def publishers(self, topic: str) -> set:
        return {i.node_name for i in self.node.get_publishers_info_by_topic(topic)}

    def _on_trajectory(self, msg) -> None:
        self.received += 1

    # ----- processes --------------------------------------------------------------------
    def start(self, name: str) -> None:
        if name == READER:
            self.reader = self.node.create_subscription(JointTrajectory, "joint_trajectory", self._on_trajectory,
                                                        qos.JOINT_TRAJECTORY)
            return
        package = {"sim": "cea_arm_sim", "controller": "cea_arm_control", "planner": "cea_arm_planner"}[name]
        args = ["--ros-args"]
        if name == "sim":
            q = "[" + ", ".join(repr(float(v)) for v in self.q_last) + "]"
            args += ["-p", "mode:=lockstep", "-p", f"initial_positions:={q}"]
        if name == "planner":
            args += ["-p", f"command_interface:={self.command_interface}"]
        self.procs[name] = self.group.start_command(
            [*self.prefix[name], str(resolve_executable(package, name)), *args], name=name)

    def stop(self, names) -> None:
        """Stop ``names`` together (SIGINT to all, then each waited for) and see them leave the graph."""
        if READER in names and self.reader is not None:
            self.node.destroy_subscription(self.reader)
            self.reader = None
        procs = [self.procs.pop(name) for name in names if name in self.procs]
        for proc in procs:
            try:
                os.killpg(proc.popen.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for proc in procs:
            self.group.stop(proc, timeout=10.0)
        gone = {"sim": lambda: "cea_arm_sim" not in self.publishers("/joint_states"),
                "controller": lambda: trajectory_reader(CONTROLLER) not in self.readers(),
                "planner": lambda: self.goal_pub.get_subscription_count() == 0}
        for name in names:
            if name in gone:
                self.spin_until(gone[name], TIMEOUT, f"{name} to leave the graph")

    # ----- one round --------------------------------------------------------------------
    def restarts(self, k: int) -> list:
        """What round ``k`` starts: everything in round 1, then a random non-empty part."""
        if k == 1:
            return [*PROCESSES, READER]
        while True:
            chosen = [name for name in (*PROCESSES, READER) if self.rng.random() < 0.5]
            if "sim" in chosen and "controller" not in chosen:
                chosen.append("controller")
            if any(name in chosen for name in PROCESSES):
                return chosen

    def round(self, k: int) -> dict:
        chosen = self.restarts(k)
        self.refresh_state()
        began = time.monotonic()
        self.stop([name for name in chosen if name in self.procs or name == READER])
        stopped = time.monotonic()
        order = self.rng.sample(chosen, len(chosen))
        goal = max(self.goals, key=lambda g: float(np.abs(g - self.q_last).max()))
        for i, name in enumerate(order):
            if i:
                time.sleep(self.rng.uniform(0.0, MAX_GAP))
            self.start(name)
        started = time.monotonic()
        self.spin_until(lambda: self.goal_pub.get_subscription_count() > 0, TIMEOUT, "the planner's goal subscription")
        sent = time.monotonic()
        resent = 0
        while True:
            n = len(self.statuses)
            self.goal_pub.publish(JointTrajectoryPoint(positions=goal.tolist(),
                                                       time_from_start=duration_from_seconds(0.0)))
            self.spin_until(lambda: answers(self.statuses[n:]), STATUS_TIMEOUT, "the planner's status")
            status = answers(self.statuses[n:])[0]
            values = status_values(status)
            # No state yet (the planner's joint_states reader has not matched the simulator's
            # writer): refused before planning, nothing sent; sent again at once.
            if values.get("refusal") != "no_state" or time.monotonic() - sent > TIMEOUT:
                break
            resent += 1
        result = {"round": k, "order": order, "stop": round(stopped - began, 3), "goal_after": round(sent - started, 3),
                  "answer_after": round(time.monotonic() - sent, 3), "no_state_resends": resent}
        if status.level != DiagnosticStatus.OK:
            result.update(outcome="error", refusal=values.get("refusal"), message=status.message)
            return result
        # OK: wait in simulated time for the plan's end plus SETTLE_TIME, counted from the
        # first state taken from now on (the simulator may have restarted, at time 0), then
        # judge where the arm is.
        take_newest(self.states)
        t_end = None

        def settled() -> bool:
            nonlocal t_end
            if not self.refresh_state():
                return False
            if t_end is None:
                t_end = self.t_last + float(values["duration"]) + SETTLE_TIME
            return float(np.abs(self.q_last - goal).max()) < SETTLED or self.t_last >= t_end

        answered = time.monotonic()
        self.spin_until(settled, TIMEOUT, "the simulated time to pass the plan's end")
        error = float(np.abs(self.q_last - goal).max())
        result.update(outcome="executed" if error < SETTLED else "lost", distance=round(error, 5),
                      judged_after=round(time.monotonic() - answered, 3), message=status.message)
        return result

    def close(self) -> None:
        self.group.close()
        self.executor.shutdown()
        self.node.destroy_node()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--log-dir", required=True)
    parser.add_argument("--command-interface", choices=("action", "topic"), default="action",
                        help="the planner's command_interface")
    parser.add_argument("--robot-prefix", default="", help="command put in front of the simulator's and controller's")
    parser.add_argument("--workstation-prefix", default="", help="command put in front of the planner's")
    args = parser.parse_args(argv)
    rclpy.init()
    rounds = Rounds(args)
    results = []
    try:
        for k in range(1, args.rounds + 1):
            results.append(rounds.round(k))
            print(f"round {json.dumps(results[-1])}", flush=True)
    except RuntimeError as err:
        print(f"plan_rounds: round {len(results) + 1}: {err}", flush=True)
        return 1
    finally:
        rounds.close()
        rclpy.try_shutdown()
    counts = {outcome: sum(r["outcome"] == outcome for r in results) for outcome in ("executed", "error", "lost")}
    refusals: dict = {}
    for r in results:
        if r["outcome"] == "error":
            refusals[r["refusal"]] = refusals.get(r["refusal"], 0) + 1
    print("RESULT " + json.dumps({"rounds": len(results), **counts, "refusals": refusals,
                                  "received_by_own_reader": rounds.received}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
