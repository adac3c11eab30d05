"""One commander per arm: simulator + controllers (+ a foreign writer), separate processes.

The experiment of a user who starts a second controller by mistake: a second controller
(renamed, its joint_trajectory remapped) beside the one commanding, each given a 1 s move of
joint 2 (+0.5 rad to the first, -0.5 rad to the second), and a writer that ignores the rule
(the gravity responder, 20 N m on joint 2 added) answering every state too. Counts come from
each writer's own publication sequence numbers (``cea_arm_ros.testing.WriterCounts``).
"""

import ast
import re
import sys

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from control_msgs.action import FollowJointTrajectory
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cea_arm_model import TRACKING_TOLERANCE, load_params, quintic
from cea_arm_ros import qos
from cea_arm_ros.messages import to_ns
from cea_arm_ros.polled import passive_subscription, take_all, take_newest
from cea_arm_ros.testing import WriterCounts

ARM = load_params()
NAMES = list(ARM.joint_names)
NS = 1_000_000_000
FIRST, SECOND = "/cea_arm_controller", "/cea_arm_controller_2"
FOREIGN = {"lockstep": "/gravity_responder", "realtime": "/foreign_writer"}
#: Realtime: a writer of 250 commands a second (G(q_di) + 20 N m on joint 2): a responder answering
#: every state beside three 1 kHz nodes would take the CPU the commanding controller needs.
FOREIGN_WRITER = """
import time
import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState
from cea_arm_model import gravity_torque, load_params
from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros import qos
rclpy.init()
node = rclpy.create_node("foreign_writer")
pub = node.create_publisher(JointState, "effort_commands", qos.EFFORT_COMMANDS)
arm = load_params()
tau = gravity_torque(arm, load_report_scenario().q_di)
tau[1] += 20.0
msg = JointState(name=list(arm.joint_names), effort=[float(v) for v in tau])
# Publish only once the simulator's reader and the test's have matched, so that every message
# numbered (the publication sequence numbers the test counts) can reach the simulator.
while pub.get_subscription_count() < 2:
    rclpy.spin_once(node, timeout_sec=0.05)
time.sleep(0.5)
published = 0


def publish():
    global published
    published += 1  # first: the SIGINT that ends it may come right after a publish
    pub.publish(msg)


node.create_timer(0.004, publish)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print(f"published {published} effort_commands", flush=True)
"""
pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]


def _controller(processes, mode, *ros_args, name):
    return processes.start("cea_arm_control", "controller", [
        "--ros-args", "-p", f"mode:={mode}", "-p", "use_sim_time:=true", *ros_args], name=name)


def _foreign_writer(processes, mode):
    """A writer that ignores the rule: lockstep, the gravity responder (answers every state,
    20 N m added on joint 2); realtime, FOREIGN_WRITER."""
    if mode == "lockstep":
        return processes.start_command([sys.executable, "-m", "cea_arm_control.gravity_responder", "--ros-args",
                                        "-p", "effort_offset:=[0.0, 20.0, 0.0, 0.0, 0.0, 0.0]"], name="responder")
    return processes.start_command([sys.executable, "-c", FOREIGN_WRITER], name="foreign_writer")


def _sim_line(proc, processes):
    processes.stop(proc)
    lines = [x for x in proc.log_text().splitlines() if "diagnostics:" in x]
    assert lines, proc.log_text()[-2000:]
    return lines[-1]


def _joint2_move(q0, dq, duration=1.0):
    """A quintic of joint 2 by ``dq`` [rad] from ``q0`` over ``duration`` s, sampled every 10 ms."""
    t = np.linspace(0.0, duration, 101)
    q1 = q0.copy()
    q1[1] += dq
    q, qd, qdd = quintic(q0, q1, duration, t)
    return t, q, qd, qdd, q1


class Arm:
    """What the test watches, taken in batches (passive subscriptions: no callback per 1 kHz
    message, so the test process keeps up in realtime too): the newest state, the tracking
    errors (stamp -> q_d - q) and each effort_commands writer's count."""

    def __init__(self, tn):
        self.tn = tn
        self.states = passive_subscription(tn.node, JointState, "joint_states", qos.with_depth(qos.JOINT_STATES, 1))
        self.error_sub = passive_subscription(tn.node, JointState, "tracking_error",
                                              qos.with_depth(qos.TRACKING_ERROR, 10000))
        self.errors: dict = {}
        self.writers = WriterCounts(tn, JointState, "effort_commands", qos.EFFORT_COMMANDS)
        self.newest = None

    def poll(self) -> None:
        for msg, _ in take_all(self.error_sub):
            self.errors[to_ns(msg.header.stamp)] = np.array(msg.position)
        newest = take_newest(self.states)
        if newest is not None:
            self.newest = (to_ns(newest.header.stamp), np.array(newest.position))
        self.writers.poll()

    def time(self) -> int:
        return self.newest[0] if self.newest else -1

    def wait(self, predicate, timeout: float, what: str) -> None:
        def check():
            self.poll()
            return predicate()
        assert self.tn.spin_until(check, timeout), what

    def published(self) -> dict:
        return self.writers.by_name(self.writers.published)


# Realtime needs the CPU on time: on the shared 2-core test machine (load up to 10) a rerun keeps
# the check meaningful, as for the other realtime tests.
@pytest.mark.parametrize("mode", ["lockstep", pytest.param("realtime", marks=pytest.mark.flaky(reruns=2))])
def test_a_second_controller_stays_passive_and_a_foreign_writer_is_refused(processes, ros_node, mode,
                                                                          trajectory_maker):
    arm = Arm(ros_node)
    trajectory = {topic: ros_node.node.create_publisher(JointTrajectory, topic, qos.JOINT_TRAJECTORY)
                  for topic in ("joint_trajectory", "joint_trajectory_2")}
    # command_timeout 0.5 s: a controller held up 0.1 s on the loaded test machine would lose the arm
    # (realtime brakes, then the next writer may take over: the foreign one here).
    sim = processes.start("cea_arm_sim", "sim", ["--ros-args", "-p", f"mode:={mode}", "-p", "command_timeout:=0.5"])
    first = _controller(processes, mode, name="first")
    arm.wait(lambda: len(arm.errors) > 20 and arm.time() > 0, 60.0, "the loop did not start")
    second = _controller(processes, mode, "-r", "__node:=cea_arm_controller_2", "-r",
                         "joint_trajectory:=joint_trajectory_2", name="second")
    foreign = _foreign_writer(processes, mode)
    assert ros_node.spin_until(lambda: "not commanding: another writer" in second.log_text(), 60.0), \
        second.log_text()[-2000:]
    # The refusal names the commanding controller (at once, or once discovery has told its node).
    assert ros_node.spin_until(lambda: any(re.search(FIRST + r"[ ,]", x) for x in second.log_text().splitlines()
                                           if "not commanding" in x), 10.0), second.log_text()[-2000:]
    arm.wait(lambda: arm.published().get(FOREIGN[mode], 0) > 50, 60.0, "the foreign writer never published")

    # The two moves, one to each controller; the second is passive and refuses its own.
    for topic in trajectory:
        arm.wait(lambda: trajectory[topic].get_subscription_count() > 0, 30.0, f"no reader of {topic}")
    t0, q0 = arm.newest
    t, q, qd, qdd, up = _joint2_move(q0, +0.5)
    trajectory["joint_trajectory"].publish(trajectory_maker(NAMES, t, q, qd, qdd))
    t, q, qd, qdd, _ = _joint2_move(q0, -0.5)
    trajectory["joint_trajectory_2"].publish(trajectory_maker(NAMES, t, q, qd, qdd))
    assert ros_node.spin_until(lambda: "accepted trajectory: 101 points over 1.0000 s" in first.log_text(), 10.0)
    assert ros_node.spin_until(lambda: "refused trajectory: this controller is passive" in second.log_text(), 10.0)
    end = t0 + int(1.3 * NS)
    arm.wait(lambda: arm.time() >= end and max(arm.errors) >= end, 90.0, f"simulated time at {arm.time()} ns")

    # The first controller's move completes within its tracking bound (realtime: with its states
    # answered on time, which a heavily loaded machine does not give; the rerun above covers that).
    err = np.array([e for s, e in sorted(arm.errors.items()) if t0 < s <= end])
    assert len(err) > 1000 and np.abs(err).max() < TRACKING_TOLERANCE, (len(err), np.abs(err).max(axis=0))
    assert abs(arm.newest[1][1] - up[1]) < TRACKING_TOLERANCE, (arm.newest, up)

    # Counts: the foreign writer's commands all refused, the first controller's all accepted, the
    # second published none.
    processes.stop(foreign)
    processes.stop(second)
    assert "updates: 0;" in second.log_text(), second.log_text()[-2000:]
    processes.stop(first)
    ros_node.spin(0.3)
    arm.poll()
    published = arm.published()
    line = _sim_line(sim, processes)
    accepted = int(re.search(r"commands accepted (\d+)", line).group(1))
    foreign_counts = ast.literal_eval(re.search(r"refused from writers not commanding (\{.*?\})", line).group(1))
    assert SECOND not in published, published
    # Every command the simulator got from the foreign writer was refused: as many as the test saw
    # it publish, or more (its last ones may reach the simulator and not the test before it exits),
    # and no more than it says it published.
    own = int(re.search(r"published (\d+) effort_commands", foreign.log_text()).group(1))
    assert set(foreign_counts) == {FOREIGN[mode]}, (foreign_counts, published)
    assert published[FOREIGN[mode]] <= foreign_counts[FOREIGN[mode]] <= own, (foreign_counts, published, own)
    assert accepted == published[FIRST], (accepted, published)
    assert "refused {}" in line and "(1 so far)" in line, line


def test_a_stopped_controller_is_replaced_after_the_brakes(processes, ros_node):
    """Lockstep: the commanding controller is stopped (SIGINT): the brakes hold the arm, and a
    controller started then takes over (the simulator logs both)."""
    arm = Arm(ros_node)
    sim = processes.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep", "-p", "lockstep_timeout:=0.2"])
    first = _controller(processes, "lockstep", name="first")
    arm.wait(lambda: len(arm.errors) > 20, 60.0, "the loop did not start")
    processes.stop(first)
    assert ros_node.spin_until(lambda: "no longer commands the arm" in sim.log_text(), 30.0), sim.log_text()[-2000:]
    assert ros_node.spin_until(lambda: "brakes engaged for the period" in sim.log_text(), 30.0), sim.log_text()[-2000:]
    arm.poll()
    braked_at = arm.time()
    replacement = _controller(processes, "lockstep", name="replacement")
    assert ros_node.spin_until(lambda: "/cea_arm_controller takes over the arm" in sim.log_text(), 60.0), \
        sim.log_text()[-2000:]
    arm.wait(lambda: max(arm.errors) > braked_at + 100 * NS // 1000, 60.0, "no loop again")
    assert "not commanding" not in replacement.log_text()
    log = sim.log_text()
    assert log.index("no longer commands") < log.index("brakes engaged") < log.index("takes over"), log[-3000:]
    assert "brakes released" in log
    line = _sim_line(sim, processes)
    # (an answer the replacement sent while a braked period advanced past its state is refused as stale)
    assert "(2 so far)" in line and "refused from writers not commanding {}" in line, line


def _send_goal(tn):
    """A one-point FollowJointTrajectory goal to the controller's action: its (status, Result)."""
    from rclpy.action import ActionClient
    from trajectory_msgs.msg import JointTrajectoryPoint

    from cea_arm_ros.messages import duration_from_ns

    client = ActionClient(tn.node, FollowJointTrajectory, "cea_arm_controller/follow_joint_trajectory")
    try:
        assert client.wait_for_server(timeout_sec=20.0), "no follow_joint_trajectory server"
        goal = FollowJointTrajectory.Goal()
        goal.trajectory.joint_names = list(load_params().joint_names)
        goal.trajectory.points = [JointTrajectoryPoint(positions=[0.0] * 6, time_from_start=duration_from_ns(10**9))]
        sent = client.send_goal_async(goal)
        assert tn.spin_until(sent.done, 20.0), "no goal response"
        result = sent.result().get_result_async()
        assert tn.spin_until(result.done, 20.0), "no result"
        return result.result().status, result.result().result
    finally:
        client.destroy()


@pytest.mark.parametrize("exit_on_conflict", [False, True])
def test_a_controller_refuses_to_command_beside_another_writer(processes, feeder, exit_on_conflict):
    """Another writer on effort_commands at the first state: logged, no command (passive, ERROR on
    /diagnostics) or exit status 1 with --exit-on-conflict."""
    other = feeder.tn.node.create_publisher(JointState, "effort_commands", qos.EFFORT_COMMANDS)
    args = ["--exit-on-conflict"] if exit_on_conflict else []
    ctl = processes.start("cea_arm_control", "controller", [*args, "--ros-args", "-p", "state_timeout:=5.0"])
    feeder.wait_connected()
    assert feeder.tn.spin_until(lambda: feeder.tn.node.count_publishers("effort_commands") >= 2, 30.0)
    assert feeder.feed(0, np.zeros(6), timeout=1.0) is None, "it commanded beside another writer"
    reason = f"another writer commands this arm: /cea_arm_test_probe publishes /effort_commands"
    if exit_on_conflict:
        assert feeder.tn.spin_until(lambda: not ctl.running, 20.0), "still running"
        assert ctl.popen.returncode == 1
        assert f"cannot command: {reason}" in ctl.log_text()
    else:
        assert f"not commanding: {reason}" in ctl.log_text()
        statuses = []
        feeder.tn.node.create_subscription(
            DiagnosticArray, "/diagnostics",
            lambda m: statuses.extend(x for x in m.status if x.name == "/cea_arm_controller: control"), 10)
        assert feeder.tn.spin_until(lambda: statuses, 10.0), "no /diagnostics from the controller"
        assert statuses[-1].level == DiagnosticStatus.ERROR and "passive: another writer" in statuses[-1].message
        assert feeder.feed(1_000_000, np.zeros(6), timeout=0.5) is None
        status, result = _send_goal(feeder.tn)
        assert status == GoalStatus.STATUS_ABORTED and result.error_code == FollowJointTrajectory.Result.INVALID_GOAL
        assert result.error_string == f"this controller is passive: {reason} (one commander per arm)"
        assert ctl.running
    del other
