"""``cea_arm_bringup container``: several nodes of the stack in one process.

It runs the nodes as their own executables do: the controller and the simulator in lockstep
give the same states, bit for bit, as two processes; parameters scoped to one node reach that
node only; a bad one stops the process in one line; SIGINT ends every node (each logs its
summary) with status 0; a wrong command line is one usage line.
"""

from __future__ import annotations

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros import qos
from cea_arm_ros.messages import to_ns

MS = 1_000_000
#: Simulated time [ns] over which the two runs are compared: the arm sags from q_di under the payload.
COMPARED = 400 * MS

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]


def _states(ros_node):
    """({stamp ns: (q, qdot, effort)} of every joint_states the test node receives, the subscription)."""
    states: dict = {}
    sub = ros_node.node.create_subscription(
        JointState, "joint_states",
        lambda m: states.setdefault(to_ns(m.header.stamp), (tuple(m.position), tuple(m.velocity), tuple(m.effort))),
        qos.with_depth(qos.JOINT_STATES, 10000))
    return states, sub


def _hold_run(processes, ros_node, start) -> dict:
    """Start the loop (``start()``), record its states until COMPARED, stop it; the states recorded
    (by a subscription of its own: none of another run's messages)."""
    states, sub = _states(ros_node)
    procs = start()
    assert ros_node.spin_until(lambda: states and max(states) >= COMPARED, 60.0), \
        "\n".join(p.log_text()[-1500:] for p in procs)
    ros_node.spin(0.2)
    ros_node.node.destroy_subscription(sub)
    for proc in procs:
        assert processes.stop(proc, timeout=20.0) == 0, proc.log_text()[-3000:]
    return states


def test_one_process_gives_the_states_of_two(processes, ros_node):
    """Lockstep is deterministic: holding from the report's q_di with a 3 kg payload the controller
    does not model (the arm sags), the states of the controller and the simulator in one
    container equal those of the two as processes of their own, bit for bit."""
    q0 = "[" + ", ".join(repr(float(v)) for v in load_report_scenario().q_di) + "]"

    def robot():   # mode: both nodes have it; initial_positions: the simulator's, scoped to it
        return [processes.start("cea_arm_bringup", "container", ["controller", "sim", "--ros-args", "-p", "mode:=lockstep",
                                                            "-p", f"cea_arm_sim:initial_positions:={q0}",
                                                            "-p", "cea_arm_sim:payload_mass:=3.0"])]

    def separate():
        ctl = processes.start("cea_arm_control", "controller", ["--ros-args", "-p", "mode:=lockstep"])
        return [ctl, processes.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep",
                                                            "-p", f"initial_positions:={q0}",
                                                            "-p", "payload_mass:=3.0"])]

    one = _hold_run(processes, ros_node, robot)
    two = _hold_run(processes, ros_node, separate)
    common = sorted(s for s in set(one) & set(two) if s <= COMPARED)
    assert len(common) > 300, f"only {len(common)} stamps recorded in both runs"
    moved = max(np.abs(np.subtract(one[s][0], one[0][0])).max() for s in common)
    assert moved > 1e-6, "the arm did not move under the hold: the comparison would say nothing"
    differ = [s for s in common if one[s] != two[s]]
    assert not differ, f"{len(differ)} of {len(common)} states differ, first at {differ[0] / MS} ms"


def test_scoped_parameters_bad_values_and_sigint(processes, ros_node):
    states, _ = _states(ros_node)
    robot = processes.start("cea_arm_bringup", "container", [
        "sim", "controller", "planner", "--ros-args", "-p", "cea_arm_sim:mode:=lockstep",
        "-p", "cea_arm_controller:mode:=lockstep", "-p", "cea_arm_controller:law:=computed_torque",
        "-p", "cea_arm_sim:payload_mass:=2.0", "-p", "cea_arm_planner:cartesian_speed:=0.5"], name="robot")
    assert ros_node.spin_until(lambda: len(states) > 50, 60.0), robot.log_text()[-3000:]
    log = robot.log_text()
    assert "ready: law=computed_torque" in log and "payload 2 kg" in log, log[-3000:]
    assert ros_node.spin_until(lambda: "/cea_arm_planner" in {f"/{n}" for n in ros_node.node.get_node_names()}, 30.0)
    assert "unknown parameter" not in log, log[-3000:]          # each scoped -p reached its own node only
    assert processes.stop(robot, timeout=20.0) == 0, robot.log_text()[-3000:]
    log = robot.log_text()
    assert "[cea_arm_controller]: updates:" in log and "[cea_arm_sim]: diagnostics:" in log, log[-3000:]

    bad = processes.start("cea_arm_bringup", "container", ["controller", "sim", "--ros-args",
                                                           "-p", "cea_arm_sim:mode:=warp"], name="bad")
    assert bad.popen.wait(timeout=60) == 1, bad.log_text()[-3000:]
    lines = [line for line in bad.log_text().splitlines() if "FATAL" in line or "Traceback" in line]
    assert len(lines) == 1 and "[cea_arm_sim]: invalid parameter mode" in lines[0], bad.log_text()[-3000:]


@pytest.mark.parametrize("argv, words", [([], "no node named"), (["sim", "wrist"], "unknown node wrist"),
                                         (["sim", "sim"], "a node named twice"), (["sim", "--fast"], "unknown option --fast")])
def test_a_wrong_command_line_is_one_usage_line(processes, argv, words):
    proc = processes.start("cea_arm_bringup", "container", argv, name="wrong")
    assert proc.popen.wait(timeout=60) == 2, proc.log_text()
    lines = proc.log_text().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("usage: container") and words in lines[0], lines
