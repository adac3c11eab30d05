"""The planner node over its topics, in its own process, on the test's ROS_DOMAIN_ID.

The test node plays the arm: it publishes ``joint_states`` at a fixed configuration,
sends goals and checks what comes back as plans and on ``planner_status`` by recomputing it
with the model (forward kinematics, inverse dynamics). It also plays the controller: the
planner is told its node is the controller (``controller_name``), so the test's
``follow_joint_trajectory`` action server (``FakeController``; or, with
``command_interface:=topic``, its ``joint_trajectory`` reader) is the one a plan goes to.
"""

import math
import time

import numpy as np
import pytest

from cea_arm_model import TRACKING_TOLERANCE, check_torques, load_params, tool_position
from cea_arm_ros import qos
from cea_arm_ros.messages import duration_from_seconds, to_seconds
from cea_arm_ros.diagnostics import status_values
from cea_arm_ros.testing import TEST_NODE_NAME, diagnostics_of

PARAMS = load_params()
JOINTS = [f"joint{i}" for i in range(1, 7)]
# doc/robot.md: the report's configurations, Q8 case-2 point = the end of the Q9 line.
Q_I = np.array([-np.pi / 2, 0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
Q_F = np.array([0, np.pi / 4, 0, np.pi / 2, np.pi / 2, 0])
X_GOAL = np.array([0.64, -0.10, 1.14])
Q_INSIDE = np.array([-0.5, 0.5, -1.0, 0.0, 0.5, 0.0])  # the README's example goal: 0.5 rad or more inside
START_TIMEOUT = 30.0  # the machine is shared: generous
#: The test's node (the ros_node fixture's), named to the planner as its controller.
PROBE_NODE = TEST_NODE_NAME
REPLY_TIMEOUT = 20.0


class FakeController:
    """The test node's ``~/follow_joint_trajectory`` server (the planner's controller_name names the
    test node): keeps each goal's trajectory in ``trajectories`` and answers as ``mode`` says:
    ``succeed`` at once, ``reject``, ``abort`` with ``abort_with`` (error code, string), or ``hold``
    (the goal runs until ``release``)."""

    def __init__(self, ros_node, trajectories):
        from control_msgs.action import FollowJointTrajectory
        from rclpy.action import ActionServer

        node = ros_node.node

        self.trajectories = trajectories
        self.mode = "succeed"
        self.abort_with = (FollowJointTrajectory.Result.INVALID_GOAL, "")
        self.held: list = []  # (goal handle, rclpy Future) of the held goals
        self._action = FollowJointTrajectory
        self.server = ActionServer(node, FollowJointTrajectory, "~/follow_joint_trajectory",
                                   execute_callback=self._execute, goal_callback=self._goal)
        self.destroyed = False
        ros_node.add_cleanup(self.destroy)

    def destroy(self):
        """The server leaves the graph (once)."""
        if not self.destroyed:
            self.destroyed = True
            self.server.destroy()

    def _goal(self, request):
        from rclpy.action import GoalResponse

        if self.mode == "reject":
            return GoalResponse.REJECT
        self.trajectories.append(request.trajectory)
        return GoalResponse.ACCEPT

    async def _execute(self, handle):
        from rclpy.task import Future

        result = self._action.Result()
        mode, (code, text) = self.mode, self.abort_with
        if mode == "hold":
            released = Future()
            self.held.append((handle, released))
            mode, (code, text) = await released
        if mode == "abort":
            result.error_code, result.error_string = code, text
            handle.abort()
        else:
            handle.succeed()
        return result

    def release(self, mode="succeed", code=0, text=""):
        """End the oldest held goal: ``succeed`` or ``abort`` with (code, text)."""
        _, released = self.held.pop(0)
        released.set_result((mode, (code, text)))


class ArmProbe:
    """Test-side topics: a fake joint_states source, goal publishers, reply recorders and (``serve``)
    the fake controller's action server; with ``serve=False`` a ``joint_trajectory`` reader instead."""

    def __init__(self, ros_node, q_state=None, serve=True):
        from diagnostic_msgs.msg import DiagnosticStatus
        from geometry_msgs.msg import PointStamped
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        self.ros = ros_node
        node = ros_node.node
        self.trajectories, self.statuses = [], []
        self.controller = FakeController(ros_node, self.trajectories) if serve else None
        if not serve:
            node.create_subscription(JointTrajectory, "joint_trajectory", self.trajectories.append,
                                     qos.JOINT_TRAJECTORY)
        node.create_subscription(DiagnosticStatus, "planner_status", self.statuses.append, qos.PLANNER_STATUS)
        self.joint_goal_pub = node.create_publisher(JointTrajectoryPoint, "joint_goal", qos.JOINT_GOAL)
        self.cartesian_goal_pub = node.create_publisher(PointStamped, "cartesian_goal", qos.CARTESIAN_GOAL)
        self.state_pub = node.create_publisher(JointState, "joint_states", qos.JOINT_STATES)
        self.q_state = None if q_state is None else np.asarray(q_state, dtype=float)
        self.qdot_state = np.zeros(6)
        self._state_msg = JointState
        node.create_timer(0.01, self._publish_state)

    def _publish_state(self):
        if self.q_state is not None:
            msg = self._state_msg(name=JOINTS, position=self.q_state.tolist(),
                                  velocity=self.qdot_state.tolist())
            msg.header.stamp = self.ros.node.get_clock().now().to_msg()
            self.state_pub.publish(msg)

    def wait_for_planner(self):
        ok = self.ros.spin_until(lambda: self.joint_goal_pub.get_subscription_count() > 0
                                 and self.cartesian_goal_pub.get_subscription_count() > 0
                                 and self.state_pub.get_subscription_count() > 0
                                 and self.ros.node.count_publishers("planner_status") > 0, START_TIMEOUT)
        assert ok, "the planner did not come up"
        self.ros.spin(0.3)  # let a few joint_states arrive

    def joint_goal(self, positions, duration=0.0):
        from trajectory_msgs.msg import JointTrajectoryPoint

        msg = JointTrajectoryPoint(positions=[float(v) for v in positions],
                                   time_from_start=duration_from_seconds(duration))
        return self._send(self.joint_goal_pub, msg)

    def cartesian_goal(self, point, frame_id=""):
        from geometry_msgs.msg import PointStamped

        msg = PointStamped()
        msg.header.frame_id = frame_id
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in point)
        return self._send(self.cartesian_goal_pub, msg)

    def _send(self, pub, msg):
        """Publish a goal; its answer: the first status after it that is not a goal's result."""
        n = len(self.statuses)
        pub.publish(msg)
        assert self.ros.spin_until(lambda: answers(self.statuses[n:]), REPLY_TIMEOUT), "no planner_status reply"
        return answers(self.statuses[n:])[0]

    def result_of(self, status):
        """The result status of the goal ``status`` answered (waited for)."""
        goal = status_values(status)["goal"]

        def found():
            return [s for s in self.statuses if status_values(s).get("phase") == "result"
                    and status_values(s)["goal"] == goal]
        assert self.ros.spin_until(found, REPLY_TIMEOUT), f"no result for goal {goal}"
        return found()[0]


def answers(statuses):
    """The statuses that answer a goal (accepted, sent or refused), not goals' results."""
    return [s for s in statuses if status_values(s).get("phase") != "result"]


def trajectory_arrays(msg):
    """(t (M,), q, qdot, qddot (M, 6)) of a received JointTrajectory."""
    t = np.array([to_seconds(p.time_from_start) for p in msg.points])
    q = np.array([list(p.positions) for p in msg.points])
    qd = np.array([list(p.velocities) for p in msg.points])
    qdd = np.array([list(p.accelerations) for p in msg.points])
    return t, q, qd, qdd


def _start_planner(processes, *args, controller=PROBE_NODE):
    """The planner, whose controller is the node ``controller`` (default the test's own node)."""
    return processes.start("cea_arm_planner", "planner", ["--ros-args", "-p", "inertia_bound_samples:=4",
                                                          "-p", f"controller_name:={controller}", *args])


@pytest.mark.slow
def test_joint_goal_gives_a_rest_to_rest_trajectory_inside_the_torque_limits(processes, ros_node):
    from diagnostic_msgs.msg import DiagnosticStatus

    planner = _start_planner(processes)
    probe = ArmProbe(ros_node, Q_I)
    probe.wait_for_planner()
    status = probe.joint_goal(Q_F, 0.0)
    assert status.level == DiagnosticStatus.OK, status.message
    assert probe.ros.spin_until(lambda: probe.trajectories, REPLY_TIMEOUT)
    msg = probe.trajectories[-1]
    assert list(msg.joint_names) == JOINTS
    assert msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0  # start on receipt
    t, q, qd, qdd = trajectory_arrays(msg)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0)
    np.testing.assert_allclose(q[0], Q_I, atol=1e-9)
    np.testing.assert_allclose(q[-1], Q_F, atol=1e-9)
    for end in (0, -1):
        np.testing.assert_allclose(qd[end], 0.0, atol=1e-9)
        np.testing.assert_allclose(qdd[end], 0.0, atol=1e-6)
    torque = check_torques(PARAMS, q, qd, qdd)
    assert torque.ok, f"peak torques {torque.peak} above {torque.limit}"
    values = status_values(status)
    assert values["kind"] == "joint"
    assert float(values["duration"]) == pytest.approx(t[-1], abs=1e-6)
    assert int(values["samples"]) == len(t)
    assert float(values["peak_torque_ratio"]) == pytest.approx(np.max(torque.ratio), rel=0.05)
    bounds = {name: float(values[f"{name}_bound"]) for name in ("report", "torque", "tracking")}
    assert bounds["tracking"] > 0.0  # on by default
    assert float(values["duration"]) == pytest.approx(max(bounds.values()), abs=1e-5)
    assert values["duration_bound"] == max(bounds, key=bounds.get)
    assert "the arm was moving" not in status.message
    # q_f puts joints 1, 3, 4 and 5 on a limit (q_i: joint 5 on the other one): sent, with the warning
    near = [name for j, name in enumerate(JOINTS)
            if min(Q_F[j] - PARAMS.q_min[j], PARAMS.q_max[j] - Q_F[j]) < TRACKING_TOLERANCE]
    assert near == ["joint1", "joint3", "joint4", "joint5"]
    assert values["near_limits"] == ",".join(near)
    assert "; warning: within limit_margin 0.05 rad of a joint limit: joint1 to 0.0000 rad" in status.message
    assert "planned: " in planner.log_text() and "[WARN]" in next(
        line for line in planner.log_text().splitlines() if "within limit_margin" in line)
    # a goal well inside the limits: no warning
    status = probe.joint_goal(Q_INSIDE, 0.0)
    assert status.level == DiagnosticStatus.OK and "warning" not in status.message, status.message
    assert status_values(status)["near_limits"] == ""
    # Plans start at rest from the measured position; a moving arm is flagged in the status.
    probe.qdot_state = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    probe.ros.spin(0.3)
    status = probe.joint_goal(Q_F, 1.0)
    assert status.level == DiagnosticStatus.OK
    assert "the arm was moving (|qdot| up to 0.500 rad/s)" in status.message
    assert float(status_values(status)["start_speed"]) == pytest.approx(0.5)
    assert planner.running


@pytest.mark.slow
def test_report_cartesian_goal_stays_within_a_tenth_of_a_millimetre_of_the_line(processes, ros_node):
    from diagnostic_msgs.msg import DiagnosticStatus

    _start_planner(processes, "-p", "base_frame:=world")
    probe = ArmProbe(ros_node, Q_I)
    probe.wait_for_planner()
    status = probe.cartesian_goal(X_GOAL, "world")
    assert status.level == DiagnosticStatus.OK, status.message
    assert probe.ros.spin_until(lambda: probe.trajectories, REPLY_TIMEOUT)
    t, q, qd, qdd = trajectory_arrays(probe.trajectories[-1])
    x = tool_position(PARAMS, q)
    x_start = tool_position(PARAMS, Q_I)
    u = (X_GOAL - x_start) / np.linalg.norm(X_GOAL - x_start)
    distance = np.linalg.norm(np.cross(x - x_start, u), axis=1)  # to the line through both ends
    along = (x - x_start) @ u
    assert np.max(distance) <= 1e-4
    assert np.all(along >= -1e-4) and np.all(along <= np.linalg.norm(X_GOAL - x_start) + 1e-4)
    np.testing.assert_allclose(x[-1], X_GOAL, atol=1e-4)
    assert np.all(q >= PARAMS.q_min) and np.all(q <= PARAMS.q_max), "a joint leaves its limits"
    assert np.all(np.diff(t) > 0) and np.max(np.diff(t)) == pytest.approx(1e-3, abs=1e-9)
    values = status_values(status)
    assert values["kind"] == "cartesian" and float(values["path_error"]) <= 1e-4
    # the null-space avoidance keeps every joint it moves away from its limits: no warning
    margins = np.minimum(q - PARAMS.q_min, PARAMS.q_max - q)
    assert np.all(margins[1:].min(axis=0) >= np.minimum(margins[0], TRACKING_TOLERANCE))
    assert values["near_limits"] == "" and "warning" not in status.message, status.message
    assert float(values["duration"]) == pytest.approx(t[-1], abs=1e-6)


@pytest.mark.slow
def test_each_bad_goal_gives_an_error_status_naming_its_reason(processes, ros_node):
    from diagnostic_msgs.msg import DiagnosticStatus

    planner = _start_planner(processes)
    probe = ArmProbe(ros_node, None)  # no joint_states yet
    probe.wait_for_planner()
    status = probe.joint_goal(Q_F)
    assert status.level == DiagnosticStatus.ERROR and "no joint_states received yet" in status.message
    status = probe.cartesian_goal(X_GOAL)
    assert status.level == DiagnosticStatus.ERROR and "no joint_states received yet" in status.message

    probe.q_state = Q_I
    probe.ros.spin(0.3)
    outside = Q_F.copy()
    outside[0] = 0.5
    bad = [
        (probe.joint_goal, (Q_F[:5],), "joint_goal positions: expected shape (6,), got (5,) (5 values for 6 joints)"),
        (probe.joint_goal, ([0, math.nan, 0, 0, 0, 0],), "NaN"),
        (probe.joint_goal, (outside,), "outside the joint limits: joint1=0.5000"),
        (probe.cartesian_goal, (X_GOAL, "tool0"), "frame_id 'tool0': expected 'base'"),
        (probe.cartesian_goal, ((math.nan, 0.0, 1.0),), "NaN"),
        (probe.cartesian_goal, ((1.5, 0.0, 0.5),), "outside the reachable workspace"),
        # inside the reachable shell, but the straight line to it crosses the unreachable inner ball
        (probe.cartesian_goal, ((0.0, 0.6, 0.3),), "inside the unreachable inner ball"),
    ]
    for send, args, reason in bad:
        status = send(*args)
        assert status.level == DiagnosticStatus.ERROR, (args, status.message)
        assert reason in status.message, (reason, status.message)
        assert status.name == "cea_arm_planner"
    assert not probe.trajectories, "a refused goal must not publish a trajectory"
    # The node keeps running and still plans a good goal.
    assert planner.running
    assert probe.joint_goal(Q_F, 1.0).level == DiagnosticStatus.OK


@pytest.mark.slow
def test_a_line_that_needs_a_joint_outside_its_limits_is_refused(processes, ros_node):
    """Without null-space avoidance joint 5 leaves its range on the report's line (doc/robot.md Q10)."""
    from diagnostic_msgs.msg import DiagnosticStatus

    _start_planner(processes, "-p", "avoidance_gain:=0.0")
    probe = ArmProbe(ros_node, Q_I)
    probe.wait_for_planner()
    status = probe.cartesian_goal(X_GOAL)
    assert status.level == DiagnosticStatus.ERROR
    assert "inside the joint limits: joint 5 leaves its lower limit" in status.message


@pytest.mark.slow
def test_with_simulator_and_controller_both_goals_are_executed_and_end_where_asked(processes, ros_node):
    """Sim (lockstep, starting at q_i) + controller + planner (through the controller's action): the
    report's line, then q_f; each goal accepted, then its result 'succeeded' (the controller's default
    tolerances). With a path tolerance on joint 2 set in the controller far below its tracking error, the
    next move is accepted, then aborted: the status relays the controller's code and string. A controller
    that stops (SIGINT) with a goal running takes its action server out of the graph: the running goal
    is answered 'lost' and the next goal 'no_controller', each after controller_wait (not sent to a
    server that is gone)."""
    import os
    import signal

    from rclpy.parameter_client import AsyncParameterClient
    from diagnostic_msgs.msg import DiagnosticStatus
    from sensor_msgs.msg import JointState

    q_i = "[" + ", ".join(repr(float(v)) for v in Q_I) + "]"
    controller = processes.start("cea_arm_control", "controller")
    _start_planner(processes, "-p", "controller_wait:=3.0", controller="cea_arm_controller")
    probe = ArmProbe(ros_node, None, serve=False)  # the simulator publishes the state
    states = []
    ros_node.node.create_subscription(JointState, "joint_states", states.append, qos.with_depth(qos.JOINT_STATES, 100))
    probe.wait_for_planner()
    # Start the simulator once the controller listens, so its first lockstep state is answered.
    send_goal = "/cea_arm_controller/follow_joint_trajectory/_action/send_goal"
    assert ros_node.spin_until(lambda: ros_node.node.count_subscribers("joint_states") >= 3
                               and send_goal in dict(ros_node.node.get_service_names_and_types()),
                               START_TIMEOUT), "the controller did not come up"
    processes.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep", "-p", f"initial_positions:={q_i}"])
    assert ros_node.spin_until(lambda: len(states) > 10, START_TIMEOUT), "no joint_states from the simulator"

    def sim_time(msg):
        return to_seconds(msg.header.stamp)

    def run(send, *args, result="succeeded"):
        """Send a goal, then wait (in simulated time) for its duration plus 0.5 s to settle.

        The planner may match the simulator's publisher a little after this test node:
        while it says it has no state yet, the (refused, side-effect free) goal is resent.
        """
        deadline = time.monotonic() + START_TIMEOUT
        status = send(*args)
        while "no joint_states received yet" in status.message and time.monotonic() < deadline:
            ros_node.spin(0.2)
            status = send(*args)
        assert status.level == DiagnosticStatus.OK and status_values(status)["phase"] == "accepted", status.message
        end = sim_time(states[-1]) + float(status_values(status)["duration"]) + 0.5
        assert ros_node.spin_until(lambda: sim_time(states[-1]) >= end, 120.0), "the simulation stalled"
        outcome = probe.result_of(status)
        assert status_values(outcome)["result"] == result, outcome.message
        return outcome, np.array(states[-1].position)

    outcome, q_end = run(probe.cartesian_goal, X_GOAL)
    assert outcome.level == DiagnosticStatus.OK and outcome.message == "succeeded"
    np.testing.assert_allclose(tool_position(PARAMS, q_end), X_GOAL, atol=1e-3)
    outcome, q_end = run(probe.joint_goal, Q_F, 0.0)
    assert outcome.level == DiagnosticStatus.OK and outcome.message == "succeeded"
    np.testing.assert_allclose(q_end, Q_F, atol=1e-3)

    client = AsyncParameterClient(ros_node.node, "cea_arm_controller")
    assert ros_node.spin_until(client.services_are_ready, START_TIMEOUT), "no controller parameter services"
    assert ros_node.set_parameter(client, "constraints.joint2.trajectory", 1e-4).successful
    outcome, _ = run(probe.joint_goal, Q_INSIDE, 0.0, result="aborted")
    values = status_values(outcome)
    assert outcome.level == DiagnosticStatus.ERROR and values["error_code"] == "PATH_TOLERANCE_VIOLATED"
    assert values["error_string"].startswith("path tolerance violated on joint2: position error q_d - q ")
    assert outcome.message == f"aborted: PATH_TOLERANCE_VIOLATED: {values['error_string']}"

    assert ros_node.set_parameter(client, "constraints.joint2.trajectory", 0.0).successful
    running = probe.joint_goal(Q_F, 10.0)
    assert running.level == DiagnosticStatus.OK, running.message
    os.killpg(controller.popen.pid, signal.SIGINT)
    assert controller.popen.wait(timeout=30) == 0
    outcome = probe.result_of(running)
    assert outcome.level == DiagnosticStatus.ERROR and status_values(outcome)["result"] == "lost", outcome.message
    status = probe.joint_goal(Q_INSIDE, 1.0)
    assert status_values(status)["refusal"] == "no_controller", status.message


@pytest.mark.timeout(90)
def test_a_bad_start_up_value_stops_the_planner_with_a_one_line_reason(processes):
    """The policy of every node: a bad start-up value is logged in one line and the exit status is 1."""
    planner = _start_planner(processes, "-p", "cartesian_speed:=-1.0")
    assert planner.popen.wait(timeout=60) == 1
    log = planner.log_text()
    assert "invalid parameter cartesian_speed: must be > 0, got -1.0" in log and "Traceback" not in log


@pytest.mark.slow
def test_parameters_are_described_and_validated(processes, ros_node):
    """Start-up values are taken (an integer for a float too); bad run-time values are refused naming the
    parameter; read-only ones are refused; an unknown -p is warned about."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    planner = _start_planner(processes, "-p", "cartesian_speed:=2", "-p", "ramp_time:=0.1", "-p", "ramp_tme:=0.3")
    client = AsyncParameterClient(ros_node.node, "cea_arm_planner")
    assert ros_node.spin_until(lambda: client.services_are_ready(), START_TIMEOUT), "no parameter services"

    def call(future):
        assert ros_node.spin_until(future.done, REPLY_TIMEOUT)
        return future.result()

    values = call(client.get_parameters(["cartesian_speed", "ramp_time"])).values
    assert [v.double_value for v in values] == [2.0, 0.1]
    assert "unknown parameter 'ramp_tme' given with -p" in planner.log_text()
    names = ["base_frame", "cartesian_speed", "sample_period", "joint_sample_period", "avoidance_gain", "ramp_time",
             "path_tolerance", "torque_fraction", "start_tolerance", "inertia_bound_samples", "tracking_tolerance",
             "kp", "wait_for_subscribers", "controller_name", "controller_wait", "command_interface"]
    for descriptor in call(client.describe_parameters(names)).descriptors:
        assert descriptor.description, f"{descriptor.name} has no description"
    refused = {
        "sample_period": 0.0, "cartesian_speed": -0.5, "avoidance_gain": -1.0, "ramp_time": math.inf,
        "torque_fraction": 1.5, "base_frame": "", "joint_sample_period": "fast", "tracking_tolerance": -0.01,
        "wait_for_subscribers": 0, "kp": [1.0] * 5, "inertia_bound_samples": 5,
        "controller_name": "/arm1/cea_arm_controller", "controller_wait": 0.0, "command_interface": "topic",
    }
    for name, value in refused.items():
        result = call(client.set_parameters([Parameter(name, value=value)])).results[0]
        assert not result.successful and name in result.reason, (name, result.reason)
    result = call(client.set_parameters([Parameter("sample_period", value=0.002)])).results[0]
    assert result.successful, result.reason
    assert call(client.get_parameters(["sample_period"])).values[0].double_value == 0.002
    result = call(client.set_parameters([Parameter("cartesian_speed", value=3)])).results[0]
    assert result.successful, result.reason
    assert call(client.get_parameters(["cartesian_speed"])).values[0].double_value == 3.0


@pytest.mark.slow
def test_the_tracking_bound_uses_the_kp_parameter(processes, ros_node):
    """kp given to the planner (the controller's parameter) sets its tracking bound: with a quarter of the
    default gains the minimum-time move lasts what the model's plan with those gains says, longer than
    with the default ones."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from cea_arm_planner.inertia_bound import inertia_bound
    from cea_arm_planner.joint_plan import plan_joint_move
    from cea_arm_planner.planner_node import parameter_spec

    spec = parameter_spec()
    kp_default = np.asarray(spec["kp"].default)
    kp = kp_default / 4
    _start_planner(processes, "-p", f"kp:=[{', '.join(repr(float(v)) for v in kp)}]")
    probe = ArmProbe(ros_node, Q_I)
    probe.wait_for_planner()
    status = probe.joint_goal(Q_F, 0.0)
    assert status.level == DiagnosticStatus.OK, status.message
    mu2, _ = inertia_bound(PARAMS, 4)

    def tracking_bound(gains):
        return plan_joint_move(PARAMS, Q_I, Q_F, duration=0.0, mu2=mu2, sample_period=spec["joint_sample_period"].default,
                               torque_fraction=spec["torque_fraction"].default, tracking_kp=gains,
                               tracking_tolerance=spec["tracking_tolerance"].default).tracking_bound

    expected = tracking_bound(kp)
    assert expected > tracking_bound(kp_default)
    assert float(status_values(status)["tracking_bound"]) == pytest.approx(expected, rel=1e-5)


@pytest.mark.slow
def test_a_plan_waits_for_wait_for_subscribers_matched_readers(processes, ros_node):
    """command_interface topic, wait_for_subscribers:=2 with one joint_trajectory reader (the controller's):
    refused after controller_wait, naming the count, nothing sent; with a second reader the same goal is planned
    and both readers get it."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from trajectory_msgs.msg import JointTrajectory

    probe = ArmProbe(ros_node, q_state=Q_I, serve=False)
    proc = _start_planner(processes, "-p", "command_interface:=topic", "-p", "wait_for_subscribers:=2",
                          "-p", "controller_wait:=2.0")
    probe.wait_for_planner()
    started = time.monotonic()
    status = probe.joint_goal(Q_F, duration=1.0)
    waited = time.monotonic() - started
    assert status.level == DiagnosticStatus.ERROR, status.message
    assert "1 of the 2 subscriptions" in status.message and "wait_for_subscribers" in status.message, status.message
    assert "within 2 s (controller_wait)" in status.message and status_values(status)["refusal"] == "not_sent"
    assert waited >= 1.9, f"refused after {waited:.2f} s, without waiting for the second reader"
    ros_node.spin(0.3)
    assert not probe.trajectories, "a plan was sent to fewer readers than wait_for_subscribers"
    second = []
    ros_node.node.create_subscription(JointTrajectory, "joint_trajectory", second.append, qos.JOINT_TRAJECTORY)
    status = probe.joint_goal(Q_F, duration=1.0)
    assert status.level == DiagnosticStatus.OK, status.message
    assert ros_node.spin_until(lambda: probe.trajectories and second, REPLY_TIMEOUT), proc.log_text()[-2000:]


@pytest.mark.slow
def test_a_plan_goes_only_to_a_matched_controller_that_acknowledges_it(processes, ros_node):
    """command_interface topic: another joint_trajectory reader (the test's) is not the controller: refused
    'no_controller' after controller_wait, naming the reader waited for and the readers seen, nothing sent. Once the
    controller runs, the plan is OK and the controller accepted it. A controller that stopped
    answering (SIGSTOP) leaves the plan unacknowledged: refused 'not_acknowledged'."""
    import os
    import signal

    from diagnostic_msgs.msg import DiagnosticStatus

    probe = ArmProbe(ros_node, q_state=Q_I, serve=False)
    planner = _start_planner(processes, "-p", "command_interface:=topic", "-p", "controller_wait:=1.0",
                             controller="cea_arm_controller")
    probe.wait_for_planner()
    assert ros_node.spin_until(lambda: ros_node.node.count_subscribers("joint_trajectory") == 1, START_TIMEOUT)
    started = time.monotonic()
    status = probe.joint_goal(Q_F, duration=1.0)
    waited = time.monotonic() - started
    assert status.level == DiagnosticStatus.ERROR, status.message
    assert status_values(status)["refusal"] == "no_controller", status.message
    assert ("no controller: no reader of /joint_trajectory on node /cea_arm_controller_trajectory_intake or "
            "/cea_arm_controller (controller_name 'cea_arm_controller') within 1 s (controller_wait)") in status.message
    assert f"readers seen: /{PROBE_NODE}" in status.message, status.message
    assert waited >= 0.9, f"refused after {waited:.2f} s, without waiting for the controller"
    ros_node.spin(0.3)
    assert not probe.trajectories, "a plan was sent with no controller to receive it"

    controller = processes.start("cea_arm_control", "controller")
    assert ros_node.spin_until(lambda: "cea_arm_controller_trajectory_intake" in {
        i.node_name for i in ros_node.node.get_subscriptions_info_by_topic("/joint_trajectory")}, START_TIMEOUT)
    status = probe.joint_goal(Q_F, duration=1.0)
    assert status.level == DiagnosticStatus.OK, status.message
    accepted = f"accepted trajectory: {status_values(status)['samples']} points"
    assert ros_node.spin_until(lambda: accepted in controller.log_text(), REPLY_TIMEOUT), controller.log_text()[-2000:]

    os.killpg(controller.popen.pid, signal.SIGSTOP)
    try:
        started = time.monotonic()
        status = probe.joint_goal(Q_F, duration=2.0)
        waited = time.monotonic() - started
    finally:
        os.killpg(controller.popen.pid, signal.SIGCONT)
    assert status.level == DiagnosticStatus.ERROR, status.message
    assert status_values(status)["refusal"] == "not_acknowledged", status.message
    assert "not acknowledged by all of its 2 matched readers" in status.message, status.message
    assert "/cea_arm_controller_trajectory_intake" in status.message and "within 1 s" in status.message
    assert waited >= 0.9, f"refused after {waited:.2f} s"
    assert planner.running and controller.running


@pytest.mark.slow
def test_through_the_action_each_goal_is_answered_then_given_its_result(processes, ros_node):
    """command_interface action (the default), the test node's server as the controller: no server
    within controller_wait -> no_controller; a goal accepted -> OK 'accepted' with the plan's numbers,
    then its result with the same goal number: succeeded; rejected -> ERROR 'rejected', no result;
    aborted -> ERROR with the controller's code and string; a goal running when the next is accepted
    -> 'preempted by goal N'; a server that leaves with a goal running -> ERROR 'lost'."""
    from control_msgs.action import FollowJointTrajectory
    from diagnostic_msgs.msg import DiagnosticStatus

    codes = FollowJointTrajectory.Result
    probe = ArmProbe(ros_node, q_state=Q_I, serve=False)
    planner = _start_planner(processes, "-p", "controller_wait:=2.0")
    probe.wait_for_planner()
    started = time.monotonic()
    status = probe.joint_goal(Q_F, 1.0)
    waited = time.monotonic() - started
    values = status_values(status)
    assert status.level == DiagnosticStatus.ERROR and values["refusal"] == "no_controller", status.message
    assert values["phase"] == "refused"
    assert (f"no controller: no action server /{PROBE_NODE}/follow_joint_trajectory within 2 s "
            "(controller_wait): goal not sent") in status.message, status.message
    assert waited >= 1.9, f"refused after {waited:.2f} s, without waiting for the controller"

    server = probe.controller = FakeController(ros_node, probe.trajectories)
    status = probe.joint_goal(Q_F, 1.0)
    values = status_values(status)
    assert status.level == DiagnosticStatus.OK and values["phase"] == "accepted", status.message
    assert status.message.startswith("accepted: joint move planned: 1.0000 s"), status.message
    assert float(values["duration"]) == 1.0 and values["goal"] == "2"
    result = probe.result_of(status)
    assert result.level == DiagnosticStatus.OK and result.message == "succeeded"
    assert status_values(result)["result"] == "succeeded" and status_values(result)["kind"] == "joint"
    assert probe.statuses.index(result) > probe.statuses.index(status)
    (sent,) = probe.trajectories  # the goal's trajectory is the plan
    t, q, _, _ = trajectory_arrays(sent)
    assert list(sent.joint_names) == JOINTS and sent.header.stamp.sec == 0 and sent.header.stamp.nanosec == 0
    assert len(t) == int(values["samples"]) and t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(q[0], Q_I, atol=1e-9)
    np.testing.assert_allclose(q[-1], Q_F, atol=1e-9)

    server.mode = "reject"
    status = probe.joint_goal(Q_INSIDE, 1.0)
    assert status.level == DiagnosticStatus.ERROR and status_values(status)["refusal"] == "rejected", status.message
    assert f"the controller rejected the goal (/{PROBE_NODE}/follow_joint_trajectory)" in status.message

    server.mode, server.abort_with = "abort", (codes.PATH_TOLERANCE_VIOLATED, "joint2 off its path by 0.2 rad")
    status = probe.joint_goal(Q_INSIDE, 1.0)
    assert status.level == DiagnosticStatus.OK and status_values(status)["goal"] == "4", status.message
    result = probe.result_of(status)
    assert result.level == DiagnosticStatus.ERROR
    assert result.message == "aborted: PATH_TOLERANCE_VIOLATED: joint2 off its path by 0.2 rad"
    values = status_values(result)
    assert (values["result"], values["error_code"], values["error_string"]) == (
        "aborted", "PATH_TOLERANCE_VIOLATED", "joint2 off its path by 0.2 rad")
    assert not [s for s in probe.statuses if status_values(s)["goal"] == "3" and status_values(s)["phase"] == "result"]

    server.mode = "hold"
    first = probe.joint_goal(Q_F, 1.0)
    second = probe.cartesian_goal(X_GOAL)
    assert first.level == second.level == DiagnosticStatus.OK, (first.message, second.message)
    assert ros_node.spin_until(lambda: len(server.held) == 2, REPLY_TIMEOUT)
    server.release("abort", codes.INVALID_GOAL, "replaced by a new goal")
    result = probe.result_of(first)
    assert result.level == DiagnosticStatus.WARN and status_values(result)["result"] == "preempted"
    assert result.message == "preempted by goal 6: INVALID_GOAL: replaced by a new goal"
    server.release()
    result = probe.result_of(second)
    assert result.message == "succeeded" and status_values(result)["kind"] == "cartesian"

    running = probe.joint_goal(Q_F, 1.0)
    assert running.level == DiagnosticStatus.OK and len(server.held) == 1, running.message
    server.destroy()
    result = probe.result_of(running)
    assert result.level == DiagnosticStatus.ERROR and status_values(result)["result"] == "lost"
    assert result.message == (f"lost: the action server /{PROBE_NODE}/follow_joint_trajectory left before the "
                              "goal's result")
    assert planner.running


def _planned_reader(ros_node):
    """A list that fills with every planned_trajectory received (transient local: also those sent before)."""
    from trajectory_msgs.msg import JointTrajectory

    got = []
    ros_node.node.create_subscription(JointTrajectory, "planned_trajectory", got.append, qos.PLANNED_TRAJECTORY)
    return got


def _assert_same_plan(observed, sent):
    """``observed`` (planned_trajectory) holds exactly the points and joint order the controller got."""
    assert list(observed.joint_names) == list(sent.joint_names)
    for a, b in zip(trajectory_arrays(observed), trajectory_arrays(sent), strict=True):
        np.testing.assert_array_equal(a, b)


def _stamp_seconds(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


@pytest.mark.slow
def test_planned_trajectory_carries_each_goal_the_controller_accepted(processes, ros_node):
    """command_interface action: planned_trajectory gets the trajectory of each accepted goal, point for
    point, stamped between the goal's sending and its accepted status; a goal refused (no server,
    rejected) publishes nothing; a reader that comes later still gets the plans (transient local)."""
    from diagnostic_msgs.msg import DiagnosticStatus

    probe = ArmProbe(ros_node, q_state=Q_I, serve=False)
    planned = _planned_reader(ros_node)
    _start_planner(processes, "-p", "controller_wait:=1.0")
    probe.wait_for_planner()
    assert probe.joint_goal(Q_F, 1.0).level == DiagnosticStatus.ERROR  # no server: not sent
    server = probe.controller = FakeController(ros_node, probe.trajectories)
    for goal in (lambda: probe.joint_goal(Q_F, 1.0), lambda: probe.cartesian_goal(X_GOAL)):
        before = time.time()
        status = goal()
        after = time.time()
        assert status.level == DiagnosticStatus.OK, status.message
        assert ros_node.spin_until(lambda: len(planned) == len(probe.trajectories), REPLY_TIMEOUT)
        assert before <= _stamp_seconds(planned[-1]) <= after, (before, _stamp_seconds(planned[-1]), after)
        _assert_same_plan(planned[-1], probe.trajectories[-1])
    server.mode = "reject"
    assert probe.joint_goal(Q_INSIDE, 1.0).level == DiagnosticStatus.ERROR
    ros_node.spin(0.3)
    assert len(planned) == 2, "a rejected goal's plan was published"
    late = _planned_reader(ros_node)
    assert ros_node.spin_until(lambda: len(late) == 2, REPLY_TIMEOUT), len(late)
    for a, b in zip(late, probe.trajectories, strict=True):
        _assert_same_plan(a, b)


@pytest.mark.slow
def test_planned_trajectory_carries_each_plan_sent_on_the_topic(processes, ros_node):
    """command_interface topic: each plan sent on joint_trajectory (zero stamp) is on planned_trajectory too,
    the same points, stamped between the goal's sending and its OK status."""
    from diagnostic_msgs.msg import DiagnosticStatus

    probe = ArmProbe(ros_node, q_state=Q_I, serve=False)
    planned = _planned_reader(ros_node)
    _start_planner(processes, "-p", "command_interface:=topic")
    probe.wait_for_planner()
    before = time.time()
    status = probe.joint_goal(Q_F, 1.0)
    after = time.time()
    assert status.level == DiagnosticStatus.OK and status_values(status)["phase"] == "sent", status.message
    assert ros_node.spin_until(lambda: planned and probe.trajectories, REPLY_TIMEOUT)
    (sent,), (observed,) = probe.trajectories, planned
    assert sent.header.stamp.sec == 0 and sent.header.stamp.nanosec == 0
    assert before <= _stamp_seconds(observed) <= after
    _assert_same_plan(observed, sent)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_flood_of_goals_gets_one_status_per_goal(processes, ros_node):
    """1,000 goals at about 200/s (joint goals, every tenth a Cartesian line): 1,000 answers, one per goal
    number, each a plan accepted by the controller or a refusal saying why ('busy' when goal_queue_size
    goals wait), and one result per accepted goal; /diagnostics counts the same."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PointStamped
    from trajectory_msgs.msg import JointTrajectoryPoint

    n_goals, rate = 1000, 200.0
    planner = _start_planner(processes, "-p", "diagnostics.period:=0.2")
    probe = ArmProbe(ros_node, Q_I)
    flood = []
    ros_node.node.create_subscription(DiagnosticStatus, "planner_status", flood.append,
                                      qos.with_depth(qos.PLANNER_STATUS, 2 * n_goals))
    diagnostics = diagnostics_of(ros_node, "/cea_arm_planner: planning")
    probe.wait_for_planner()
    joint = JointTrajectoryPoint(positions=[float(v) for v in Q_F], time_from_start=duration_from_seconds(2.0))
    line = PointStamped()
    line.point.x, line.point.y, line.point.z = (float(v) for v in X_GOAL)
    started = time.monotonic()
    for k in range(n_goals):
        if k % 10 == 9:
            probe.cartesian_goal_pub.publish(line)
        else:
            probe.joint_goal_pub.publish(joint)
        ros_node.spin(max(0.0, started + (k + 1) / rate - time.monotonic()))
    sent_rate = n_goals / (time.monotonic() - started)
    answered = ros_node.spin_until(lambda: len(answers(flood)) >= n_goals, 120.0)
    accepted = [s for s in flood if status_values(s)["phase"] == "accepted"]
    results = lambda: [s for s in flood if status_values(s)["phase"] == "result"]  # noqa: E731
    ros_node.spin_until(lambda: len(results()) >= len(accepted), 20.0)
    ros_node.spin(0.5)
    numbers = sorted(int(status_values(s)["goal"]) for s in answers(flood))
    assert answered, (f"{len(flood)} statuses for {n_goals} goals, missing goal numbers "
                      f"{sorted(set(range(1, n_goals + 1)) - set(numbers))[:20]}; {planner.log_text()[-1500:]}")
    assert numbers == list(range(1, n_goals + 1)), "a goal answered twice or never"
    refused = [s for s in answers(flood) if s.level == DiagnosticStatus.ERROR]
    kinds = {status_values(s)["refusal"] for s in refused}
    assert kinds <= {"busy"}, [s.message for s in refused if status_values(s)["refusal"] != "busy"][:3]
    assert all("goal_queue_size" in s.message for s in refused)
    plans = [s for s in answers(flood) if s.level != DiagnosticStatus.ERROR]
    assert plans == accepted and int(status_values(plans[0])["goal"]) == 1
    # one result per accepted goal, after it: succeeded (the fake controller ends each goal at once)
    got = {int(status_values(s)["goal"]): s for s in results()}
    assert len(results()) == len(got) and sorted(got) == sorted(int(status_values(s)["goal"]) for s in plans)
    assert {status_values(s)["result"] for s in got.values()} == {"succeeded"}
    assert all(flood.index(got[int(status_values(s)["goal"])]) > flood.index(s) for s in plans)
    print(f"flood: {n_goals} goals at {sent_rate:.0f}/s: {len(plans)} planned, {len(refused)} refused busy")

    def final():
        done = [s for s in diagnostics if status_values(s)["goals_received"] == str(n_goals)
                and status_values(s)["queued_goals"] == "0"]
        return done[-1] if done else None

    assert ros_node.spin_until(lambda: final() is not None, 10.0), "no /diagnostics after the flood"
    values = status_values(final())
    assert int(values["plans"]) == len(plans) and int(values["refusals"]) == len(refused)
    assert int(values.get("refusals.busy", 0)) == len(refused)
    assert int(values["results.succeeded"]) == len(plans) and values["running_goals"] == "0"


@pytest.mark.slow
def test_a_late_subscriber_gets_the_last_status(processes, ros_node):
    """planner_status is transient local: a reader created after three goals were answered (and their
    results given) gets the statuses kept (the newest last); one keeping a single message gets exactly
    the newest."""
    from diagnostic_msgs.msg import DiagnosticStatus

    _start_planner(processes)
    probe = ArmProbe(ros_node, Q_I)
    probe.wait_for_planner()
    answered = []
    for duration in (1.0, 2.0, 3.0):
        answered.append(probe.joint_goal(Q_F, duration))
        answered.append(probe.result_of(answered[-1]))
    assert all(s.level == DiagnosticStatus.OK for s in answered)
    assert answered == probe.statuses
    late, newest = [], []
    ros_node.node.create_subscription(DiagnosticStatus, "planner_status", late.append, qos.PLANNER_STATUS)
    ros_node.node.create_subscription(DiagnosticStatus, "planner_status", newest.append,
                                      qos.with_depth(qos.PLANNER_STATUS, 1))
    assert ros_node.spin_until(lambda: len(late) >= 6 and newest, REPLY_TIMEOUT), (len(late), len(newest))
    ros_node.spin(0.3)
    assert [s.message for s in late] == [s.message for s in answered]
    assert len(newest) == 1 and newest[0].message == answered[-1].message == "succeeded"
    assert float(status_values(late[-2])["duration"]) == pytest.approx(3.0)
    assert status_values(newest[0])["goal"] == status_values(late[-2])["goal"] == "3"


@pytest.mark.slow
def test_planner_diagnostics_warn_for_a_period_after_a_refusal(processes, ros_node):
    """/diagnostics: values present; a refused goal makes the next status WARN (refusals per period >= 1),
    a period without one is OK again."""
    from diagnostic_msgs.msg import DiagnosticStatus

    _start_planner(processes, "-p", "diagnostics.period:=0.2")
    diagnostics = diagnostics_of(ros_node, "/cea_arm_planner: planning")
    probe = ArmProbe(ros_node, None)  # no joint_states: goals are refused
    probe.wait_for_planner()
    assert ros_node.spin_until(lambda: diagnostics, 10.0), "no /diagnostics from the planner"
    values = status_values(diagnostics[-1])
    assert {"goals_received", "plans", "refusals", "last_planning_time", "queued_goals"} <= set(values)
    assert diagnostics[-1].level == DiagnosticStatus.OK and diagnostics[-1].hardware_id == "cea_arm"
    n = len(diagnostics)
    assert probe.joint_goal(Q_F).level == DiagnosticStatus.ERROR
    assert ros_node.spin_until(lambda: any(s.level == DiagnosticStatus.WARN for s in diagnostics[n:]), 10.0)
    warned = next(s for s in diagnostics[n:] if s.level == DiagnosticStatus.WARN)
    assert "refusals +1" in warned.message and status_values(warned)["refusals.no_state"] == "1"
    n = len(diagnostics)
    assert ros_node.spin_until(lambda: len(diagnostics) > n + 1, 10.0)
    assert diagnostics[-1].level == DiagnosticStatus.OK and status_values(diagnostics[-1])["refusals"] == "1"
