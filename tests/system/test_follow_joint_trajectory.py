"""The controller's ``~/follow_joint_trajectory`` driven from another process, as MoveIt drives
a ros2_control joint_trajectory_controller: an rclpy ActionClient in the test process against
the simulator and controller as processes (lockstep), one stack shared by the module.

Expected values come from identities: feedback.error is the tracking_error the controller
published for that stamp, a held set-point (q + tracking_error) is the q measured at the
update that decided the hold, a goal's result is the one its end called for.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import uuid

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from action_client import ABORTED, ACTION, CANCELED, JOINTS, SUCCEEDED, assert_held, quintic_goal, start  # noqa: E402

from cea_arm_model import TRACKING_TOLERANCE, load_params  # noqa: E402
from cea_arm_report.scenario import load_report_scenario  # noqa: E402

ARM = load_params()
REPORT = load_report_scenario()


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    with start(tmp_path_factory.mktemp("follow_joint_trajectory") / "logs") as (probe, procs):
        yield probe


def planner_defaults():
    from cea_arm_planner.planner_node import parameter_spec

    spec = parameter_spec()
    return {p.name: p.default for p in spec}


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_the_demo_motions_through_the_action(arm):
    """The demo's three motions (cea_arm_bringup.demo_scenario), planned as the planner plans
    them, sent as goals with path tolerance = the 0.05 rad tracking criterion: each is
    accepted, sends feedback (error = the published tracking_error of its stamp, desired =
    actual + error) and succeeds, the arm at the last point within the goal tolerance."""
    from cea_arm_bringup.demo_scenario import CartesianLine, JointMove, report_scenario
    from cea_arm_planner.inertia_bound import inertia_bound
    from cea_arm_planner.joint_plan import plan_joint_move
    from cea_arm_planner.line_plan import plan_line

    p = planner_defaults()
    mu2, _ = inertia_bound(ARM, p["inertia_bound_samples"])
    goal_tol = 0.005
    for motion in report_scenario().motions:
        q_start = arm.newest_state()[1][0]
        if isinstance(motion, JointMove):
            plan = plan_joint_move(ARM, q_start, motion.goal, duration=motion.duration, mu2=mu2,
                                   sample_period=p["joint_sample_period"], torque_fraction=p["torque_fraction"],
                                   tracking_kp=p["kp"], tracking_tolerance=p["tracking_tolerance"], law=p["law"])
            t, q, qd, qdd = plan.t, plan.q, plan.qdot, plan.qddot
        else:
            assert isinstance(motion, CartesianLine)
            line = plan_line(ARM, motion.target, q_start, speed=p["cartesian_speed"], sample_period=p["sample_period"],
                             alpha=p["avoidance_gain"], ramp_time=p["ramp_time"], path_tolerance=p["path_tolerance"])
            t, q, qd, qdd = np.asarray(line.plan.t) - line.plan.t[0], line.plan.q, line.plan.qdot, line.plan.qddot
        goal = arm.goal(t, q, qd, qdd, path=TRACKING_TOLERANCE, goal_tol=goal_tol, goal_time=2.0)
        status, result, feedback = arm.run(goal)
        log = arm.procs["controller"].log_text()[-2000:]
        assert status == SUCCEEDED and result.error_code == 0, (motion.name, status, result, log)
        assert feedback, f"{motion.name}: no feedback"
        stamps = [fb.header.stamp.sec * 1_000_000_000 + fb.header.stamp.nanosec for fb in feedback]
        assert arm.spin_until(lambda: all(t in arm.states and t in arm.errors for t in stamps), 30.0)
        for fb in feedback:
            assert list(fb.joint_names) == JOINTS
            stamp = fb.header.stamp.sec * 1_000_000_000 + fb.header.stamp.nanosec
            e_pos, e_vel = arm.errors[stamp]
            np.testing.assert_array_equal(fb.error.positions, e_pos)
            np.testing.assert_array_equal(fb.error.velocities, e_vel)
            np.testing.assert_array_equal(fb.actual.positions, arm.states[stamp][0])
            np.testing.assert_allclose(fb.desired.positions, np.add(fb.actual.positions, fb.error.positions),
                                       rtol=0, atol=1e-15)
        # Succeeded at the stamp the result names: every joint within goal_tol of the last point there.
        t_done = round(float(result.error_string.split("goal reached at t = ")[1].split(" s")[0]) * 1e9 / 1e6) * 1_000_000
        assert np.abs(arm.states[t_done][0] - q[-1]).max() <= goal_tol, (motion.name, arm.states[t_done][0], q[-1])


def test_refused_goals_are_aborted_with_the_jtc_code_and_the_reason(arm):
    """Bad goals are accepted and aborted at once with FollowJointTrajectory's code and a reason
    naming what is wrong (a rejection would carry no result), and the loop goes on."""
    from builtin_interfaces.msg import Duration
    from control_msgs.msg import JointTolerance

    R = arm.FJT.Result
    q0 = arm.newest_state()[1][0]
    t = np.array([0.1, 0.2])
    q = np.array([q0, q0])

    def refused(goal, code, *words):
        status, result, feedback = arm.run(goal, timeout=60.0)
        assert (status, result.error_code) == (ABORTED, code), (words, status, result)
        for word in words:
            assert word in result.error_string, (word, result.error_string)
        assert not feedback

    refused(arm.goal(t, q, names=["bogus", *JOINTS[1:]]), R.INVALID_JOINTS, "bogus")
    refused(arm.goal(t, q, names=[JOINTS[0], *JOINTS[:5]]), R.INVALID_JOINTS, "joint1")  # repeated, joint6 missing
    refused(arm.goal(t, q[:, :5], names=JOINTS[:5]), R.INVALID_JOINTS, "joint6")
    bad = q.copy()
    bad[1, 2] = np.nan
    refused(arm.goal(t, bad), R.INVALID_GOAL, "NaN", "point 1")
    refused(arm.goal(np.array([0.2, 0.2]), q), R.INVALID_GOAL, "strictly increasing")
    over = q.copy()
    over[1, 3] = ARM.q_max[3] + 0.1
    refused(arm.goal(t, over), R.INVALID_GOAL, "joint4", "outside its limits")
    refused(arm.goal(t, q, path=[0.1, 0.1, -0.5, 0.1, 0.1, 0.1]), R.INVALID_GOAL, "path_tolerance", "joint3", "-0.5")
    refused(arm.goal(t, q, goal_tol=-2.0), R.INVALID_GOAL, "goal_tolerance", "negative")
    g = arm.goal(t, q)
    g.goal_time_tolerance = Duration(sec=-1, nanosec=500_000_000)  # -0.5 s
    refused(g, R.INVALID_GOAL, "goal_time_tolerance", "-0.5")
    g = arm.goal(t, q)
    g.path_tolerance = [JointTolerance(name="elbow", position=0.1)]
    refused(g, R.INVALID_JOINTS, "elbow")
    assert arm.spin_until(lambda: max(arm.errors) > 300_000_000, 60.0)
    refused(arm.goal(t, q, stamp_ns=1), R.OLD_HEADER_TIMESTAMP, "ended before it arrived")
    # Durations whose end passes the largest ROS time (int32 seconds).
    g = arm.goal(t, q, stamp_ns=(2**31 - 1) * 1_000_000_000)
    refused(g, R.INVALID_GOAL, "beyond the largest ROS time")
    # 10^6 points: refused by their count, before the trajectory is serialized or read.
    handle = arm.send_many_points(1_000_000)
    ctl = arm.procs["controller"]
    assert arm.spin_until(lambda: "1000000 points" in ctl.log_text(), 60.0), "no answer to 10^6 points"
    status, result = arm.result(handle, timeout=60.0)
    assert (status, result.error_code) == (ABORTED, R.INVALID_GOAL), result
    assert "1000000 points, more than max_trajectory_points" in result.error_string, result.error_string
    g = arm.goal(t, q)
    g.trajectory.points = []
    refused(g, R.INVALID_GOAL, "no points")
    # -1 erases a tolerance (JTC): accepted, and it succeeds.
    g = arm.goal(t, q, path=-1.0, goal_tol=-1.0)
    g.goal_time_tolerance = Duration(sec=-1, nanosec=0)
    status, result, _ = arm.run(g)
    assert status == SUCCEEDED, result
    assert arm.procs["controller"].running
    t_now = arm.newest_state()[0]
    assert arm.spin_until(lambda: max(arm.errors) > t_now + 100_000_000, 30.0), "the loop stopped"


def test_a_cancel_holds_the_measured_position_and_an_unknown_one_is_answered(arm):
    from action_msgs.srv import CancelGoal

    handle, feedback = arm.send(quintic_goal(arm, REPORT.q_df, 2.0))
    assert arm.spin_until(lambda: len(feedback) >= 3, 60.0), "no feedback"
    t_cancel = arm.newest_state()[0]
    cancel = handle.cancel_goal_async()
    assert arm.spin_until(cancel.done, 30.0)
    assert len(cancel.result().goals_canceling) == 1
    status, result = arm.result(handle)
    assert status == CANCELED and result.error_code == 0, (status, result)
    assert "canceled" in result.error_string
    assert_held(arm, t_cancel, "after the cancel")
    # A cancel naming no goal of this server is answered: ERROR_UNKNOWN_GOAL_ID.
    client = arm.tn.node.create_client(CancelGoal, ACTION + "/_action/cancel_goal")
    request = CancelGoal.Request()
    request.goal_info.goal_id.uuid = list(uuid.uuid4().bytes)
    future = client.call_async(request)
    assert arm.spin_until(future.done, 30.0), "unknown cancel unanswered"
    assert future.result().return_code == CancelGoal.Response.ERROR_UNKNOWN_GOAL_ID
    assert list(future.result().goals_canceling) == []


def test_preemption_by_a_goal_by_a_topic_trajectory_and_by_a_stop(arm):
    from trajectory_msgs.msg import JointTrajectory

    def log():
        return arm.procs["controller"].log_text()[-3000:]

    q_here = arm.newest_state()[1][0]
    first, fb1 = arm.send(quintic_goal(arm, REPORT.q_di, 2.0))
    assert arm.spin_until(lambda: fb1, 60.0)
    second, fb2 = arm.send(quintic_goal(arm, q_here, 0.5))
    status, result = arm.result(first)
    assert (status, result.error_code) == (ABORTED, arm.FJT.Result.INVALID_GOAL), (result, log())
    assert "preempted by goal" in result.error_string, (result.error_string, log())
    status, result = arm.result(second)
    assert status == SUCCEEDED, (result, log())
    # A joint_trajectory message preempts a goal.
    third, fb3 = arm.send(quintic_goal(arm, REPORT.q_di, 2.0))
    assert arm.spin_until(lambda: fb3, 60.0)
    q_now = np.clip(arm.newest_state()[1][0], ARM.q_min, ARM.q_max)
    msg = JointTrajectory(joint_names=JOINTS)
    msg.points = arm.goal([0.3], [q_now]).trajectory.points
    arm.topic_pub.publish(msg)
    status, result = arm.result(third)
    assert (status, result.error_code) == (ABORTED, arm.FJT.Result.INVALID_GOAL), (result, log())
    assert "preempted by a joint_trajectory message" in result.error_string, (result.error_string, log())
    # An empty one stops the arm: the goal is aborted, saying so, and the measured position held.
    fourth, fb4 = arm.send(quintic_goal(arm, REPORT.q_df, 2.0))
    assert arm.spin_until(lambda: fb4, 60.0)
    t_stop = arm.newest_state()[0]
    arm.topic_pub.publish(JointTrajectory(joint_names=JOINTS))
    status, result = arm.result(fourth)
    assert status == ABORTED and "stopped by an empty joint_trajectory message" in result.error_string, \
        (result, log())
    assert_held(arm, t_stop, "after the stop", same_update=True)


CLIENT = textwrap.dedent("""
    import sys, time, numpy as np, rclpy
    from rclpy.action import ActionClient
    from control_msgs.action import FollowJointTrajectory
    from trajectory_msgs.msg import JointTrajectoryPoint
    rclpy.init(domain_id=int(sys.argv[1]))
    node = rclpy.create_node("dying_client")
    client = ActionClient(node, FollowJointTrajectory, sys.argv[2])
    client.wait_for_server()
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = [f"joint{k}" for k in range(1, 7)]
    q = [float(v) for v in sys.argv[3].split(",")]
    goal.trajectory.points = [JointTrajectoryPoint(positions=q)]
    goal.trajectory.points[0].time_from_start.sec = 2
    future = client.send_goal_async(goal)
    rclpy.spin_until_future_complete(node, future)
    print("accepted" if future.result().accepted else "rejected", flush=True)
    time.sleep(60)
""")


@pytest.mark.slow
def test_a_client_that_dies_mid_goal(arm, tmp_path):
    """A client process killed while its goal runs: the goal completes (the controller logs its
    success), the controller and its loop go on, and the next client's goal succeeds."""
    from cea_arm_ros.processes import ros_environment

    q_goal = 0.5 * (np.asarray(REPORT.q_di) + np.asarray(REPORT.q_df))
    log = tmp_path / "client.log"
    ctl = arm.procs["controller"]
    before = ctl.log_text().count("succeeded (SUCCESSFUL)")
    env = ros_environment(arm.tn.context.get_domain_id())
    with open(log, "w") as out:
        client = subprocess.Popen([sys.executable, "-c", CLIENT, str(arm.tn.context.get_domain_id()), ACTION,
                                   ",".join(map(str, q_goal))], stdout=out, stderr=subprocess.STDOUT, env=env)
    try:
        assert arm.spin_until(lambda: "accepted" in log.read_text(), 60.0), log.read_text()
        client.send_signal(signal.SIGKILL)
        client.wait(10.0)
        assert arm.spin_until(lambda: ctl.log_text().count("succeeded (SUCCESSFUL)") > before, 60.0), \
            ctl.log_text()[-2000:]
    finally:
        if client.poll() is None:
            client.kill()
    assert arm.procs["controller"].running
    np.testing.assert_allclose(arm.newest_state()[1][0], q_goal, atol=0.01)
    status, result, _ = arm.run(quintic_goal(arm, REPORT.q_df, 0.5))
    assert status == SUCCEEDED, result


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.serial  # the goals must come faster than each ends: wall-clock timing
def test_100_goals_a_second_keep_the_loop_answering(arm):
    """100 goals in one second (10 ms apart), each preempting the one before: every goal gets
    its result (all but the last aborted as preempted, the last succeeded), and the largest gap
    between two effort_commands (the controller's own send times) while they come is within K
    times the largest in as long a window before (the criterion of the intake test)."""
    K = 10.0
    q0 = 0.5 * (np.asarray(REPORT.q_di) + np.asarray(REPORT.q_df))  # inside the limits, 0.02 rad and more
    status, result, _ = arm.run(quintic_goal(arm, q0, 0.5))
    assert status == SUCCEEDED, result
    arm.drain()
    arm.spin_until(lambda: False, 1.0)
    base_from = time.time_ns() - 1_000_000_000
    goals = [quintic_goal(arm, q0 + 0.02 * np.sin(k) * np.ones(6), 0.3, n=31, q_start=q0) for k in range(100)]
    futures = []
    t0 = time.time_ns()
    for k, goal in enumerate(goals):
        futures.append(arm.client.send_goal_async(goal))
        arm.spin_until(lambda: False, max(0.0, (t0 + (k + 1) * 10_000_000 - time.time_ns()) * 1e-9))
    t1 = time.time_ns()
    assert arm.spin_until(lambda: all(f.done() for f in futures), 60.0), "goal responses missing"
    handles = [f.result() for f in futures]
    assert all(h.accepted for h in handles)
    results = [h.get_result_async() for h in handles]
    assert arm.spin_until(lambda: all(r.done() for r in results), 120.0), "results missing"
    statuses = [r.result().status for r in results]
    assert statuses[-1] == SUCCEEDED, results[-1].result()
    assert statuses[:-1] == [ABORTED] * 99, statuses
    assert all("preempted by goal" in r.result().result.error_string for r in results[:-1])
    sent = np.array(sorted(src for src, _ in arm.command_times))

    def largest_gap(a, b):
        s = sent[(sent >= a) & (sent <= b)]
        assert s.size > 20, f"{s.size} commands in the window"
        return float(np.diff(s).max()) * 1e-9

    base, during = largest_gap(base_from, t0), largest_gap(t0, t1)
    assert during <= K * base, f"largest gap {during * 1e3:.1f} ms while 100 goals came, {base * 1e3:.1f} ms before"
