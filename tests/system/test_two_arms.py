"""Two whole stacks (sim, controller, planner) under /arm1 and /arm2 at once, no crosstalk.

Clock decision: ``/clock`` is a global name, so two simulators would both publish it.
Each arm gets its own clock instead: the simulator and the planner of arm N run with
``-r /clock:=/armN/clock`` (the controller needs no clock: it runs on the states'
stamps). Both simulators run in lockstep, each paced by its own controller, so the two
simulated times advance independently and nothing publishes the global ``/clock``.
"""

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros import qos
from cea_arm_ros.diagnostics import status_values
from cea_arm_ros.messages import duration_from_seconds, to_seconds

#: The simulators publish /clock best effort (ROS's clock QoS): a reliable reader would not match.
CLOCK_QOS = qos.with_depth(qos.CLOCK, 10)

ARMS = ("/arm1", "/arm2")


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_two_namespaced_arms_reach_their_own_goals(processes, ros_node, sysh):
    rep = load_report_scenario()
    goals = {"/arm1": np.asarray(rep.q_df), "/arm2": np.asarray(rep.q_i)}
    procs = {ns: sysh.start_stack(processes, ns=ns, clock=f"{ns}/clock") for ns in ARMS}
    node = ros_node.node
    statuses = {ns: [] for ns in ARMS}
    trajectories = {ns: [] for ns in ARMS}
    clocks = {ns: None for ns in ARMS}
    global_clock = []
    goal_pubs = {}
    for ns in ARMS:
        node.create_subscription(DiagnosticStatus, f"{ns}/planner_status", statuses[ns].append, qos.PLANNER_STATUS)
        node.create_subscription(JointTrajectory, f"{ns}/planned_trajectory", trajectories[ns].append,
                                 qos.PLANNED_TRAJECTORY)
        node.create_subscription(
            Clock, f"{ns}/clock", lambda m, ns=ns: clocks.__setitem__(ns, to_seconds(m.clock)),
            CLOCK_QOS)
        goal_pubs[ns] = node.create_publisher(JointTrajectoryPoint, f"{ns}/joint_goal", qos.JOINT_GOAL)
    node.create_subscription(Clock, "/clock", global_clock.append, CLOCK_QOS)

    expected = {f"{ns}/{n}" for ns in ARMS for n in ("cea_arm_sim", "cea_arm_controller", "cea_arm_planner")}
    sysh.wait_nodes(ros_node, expected, 90.0, processes)
    assert ros_node.spin_until(lambda: all(c is not None and c > 0.1 for c in clocks.values()), 120.0), clocks
    for ns in ARMS:
        sysh.wait_pipeline(ros_node, ns)
    # Each arm's topics have exactly its own publishers.
    for ns in ARMS:
        pubs = {i.node_namespace for i in node.get_publishers_info_by_topic(f"{ns}/joint_states")}
        assert pubs == {ns}, f"{ns}/joint_states published from {pubs}"
        pubs = {i.node_namespace for i in node.get_publishers_info_by_topic(f"{ns}/effort_commands")}
        assert pubs == {ns}, f"{ns}/effort_commands published from {pubs}"
        # Each planner drives its own arm's controller through the action.
        status = f"{ns}/cea_arm_controller/follow_joint_trajectory/_action/status"
        assert {i.node_namespace for i in node.get_subscriptions_info_by_topic(status)} == {ns}

    # Different goals, sent at once.
    for ns in ARMS:
        dur = 0.6 if ns == "/arm1" else 0.0
        goal_pubs[ns].publish(JointTrajectoryPoint(positions=[float(v) for v in goals[ns]],
                                                   time_from_start=duration_from_seconds(dur)))
    assert ros_node.spin_until(lambda: all(statuses[ns] for ns in ARMS), 60.0), "no planner_status"
    for ns in ARMS:
        assert statuses[ns][0].level == DiagnosticStatus.OK, f"{ns}: {statuses[ns][0].message}"
        assert status_values(statuses[ns][0])["phase"] == "accepted", statuses[ns][0]
    assert ros_node.spin_until(lambda: all(trajectories[ns] for ns in ARMS), 30.0)
    durations = {ns: sysh.duration_s(trajectories[ns][-1].points[-1].time_from_start) for ns in ARMS}
    t_sent = dict(clocks)
    assert ros_node.spin_until(
        lambda: all(clocks[ns] > t_sent[ns] + durations[ns] + 0.5 for ns in ARMS), 120.0), clocks

    # Each arm's plans end at its own goal only; each arm ends where it was sent.
    for ns in ARMS:
        assert len(trajectories[ns]) == 1, f"{ns} got {len(trajectories[ns])} trajectories"
        end = np.array(trajectories[ns][-1].points[-1].positions)
        np.testing.assert_allclose(end, goals[ns], atol=1e-9)
    final = {}
    subs = [node.create_subscription(JointState, f"{ns}/joint_states",
                                     lambda m, ns=ns: final.__setitem__(ns, np.array(m.position)), qos.JOINT_STATES)
            for ns in ARMS]
    assert ros_node.spin_until(lambda: len(final) == 2, 20.0)
    for ns in ARMS:
        assert np.abs(final[ns] - goals[ns]).max() < 1e-3, f"{ns} at {final[ns]}, goal {goals[ns]}"
        # The controller's result of each arm's goal: succeeded.
        assert ros_node.spin_until(lambda ns=ns: len(statuses[ns]) == 2, 20.0), [s.message for s in statuses[ns]]
        assert statuses[ns][1].message == "succeeded", f"{ns}: {statuses[ns][1].message}"
    assert np.abs(final["/arm1"] - final["/arm2"]).max() > 0.5
    assert not global_clock, "something published the global /clock"
    for sub in subs:
        node.destroy_subscription(sub)
    for ns in ARMS:
        for name, proc in procs[ns].items():
            assert proc.running, f"{ns} {name} died"
