"""``stack.launch.xml`` under the genuine ROS 2 launch, as ``ros2 launch`` runs it.

Each run starts the installed file with ``launch.LaunchService`` (``run_launch_file.py``,
the packages from the ``genuine_launch`` fixture; skipped with the reason where there are
none), waits for the stack to be up, sends a joint goal on ``joint_goal``, sees the arm
arrive on ``joint_states`` within the planner's tracking tolerance, then interrupts launch
as a terminal's Ctrl-C does (SIGINT to its process group) and finds every process it had
started gone once launch has exited: ended by that SIGINT or, at the latest, by the SIGTERM
launch sends to a process still running 5 s later (a loaded host can slow a node's exit
that much); none may need launch's SIGKILL, 5 s after that. The processes launch starts are
those the project's reader (``cea_arm_bringup.launch_xml``) reads from the same file with
the same arguments: executables, node names, namespaces, parameter files, parameters (as
the nodes read them) and remappings.

Two runs, each starting a stack (several seconds): lockstep without namespace with the
defaults (the whole stack, recording into the test's folder: the bag must be complete after
the SIGINT), realtime under ``/arm1`` with the 1 kHz loop and the planner only. A third run
checks that a launch failing at start (a package that is not installed) leaves no process
behind.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from cea_arm_bringup.launch_xml import load_launch, package_installed, stack_launch_file
from cea_arm_model import TRACKING_TOLERANCE, load_params
from cea_arm_model.joints import JOINT_NAMES
from cea_arm_ros import qos
from cea_arm_ros.testing import process_group

RUNNER = Path(__file__).with_name("run_launch_file.py")
#: The goal: joint 2 (index 1) to 0.5 rad, the others where the simulator starts them.
GOAL_JOINT, GOAL_VALUE = 1, 0.5
#: launch's default sigterm_timeout and sigkill_timeout [s]: a process still running this long
#: after the SIGINT gets SIGTERM, and SIGKILL as long after that.
SIGTERM_TIMEOUT = SIGKILL_TIMEOUT = 5.0
#: How long [s] a failed launch's process group is watched for a late start.
WATCH_AFTER_FAILURE = 2.0


def _launch(group, *arguments, name: str):
    """Start the installed stack.launch.xml with the genuine launch, in its own process group."""
    return group.start_command([sys.executable, str(RUNNER), str(stack_launch_file()), *arguments], name=name)


def _started(launch_proc) -> dict:
    """{psutil.Process: (package, executable)} of every process below launch that runs an
    executable of an installed package (``.../lib/<package>/<executable>``)."""
    found = {}
    for child in psutil.Process(launch_proc.popen.pid).children(recursive=True):
        try:
            command = child.cmdline()
        except psutil.NoSuchProcess:
            continue
        for word in command[:2]:
            parts = Path(word).parts
            if len(parts) >= 3 and parts[-3] == "lib":
                found[child] = (parts[-2], parts[-1])
                break
    return found


def _as_started(command: list) -> tuple:
    """(node name, namespace, parameter files, {parameter: value}, remaps) of a node's command
    line as launch_ros writes it: its name/value parameters are in files of its own
    (``launch_params_*``, one YAML mapping under the node's name or ``/**``)."""
    import yaml

    args = command[command.index("--ros-args") + 1:]
    name, namespace, files, params, remaps = None, "", [], {}, []
    for flag, value in zip(args[::2], args[1::2]):
        if flag == "-r" and value.startswith("__node:="):
            name = value.split(":=", 1)[1]
        elif flag == "-r" and value.startswith("__ns:="):
            namespace = value.split(":=", 1)[1].rstrip("/")
        elif flag == "-r":
            remaps.append(tuple(value.split(":=", 1)))
        elif flag == "--params-file" and Path(value).name.startswith("launch_params_"):
            (section,) = yaml.safe_load(Path(value).read_text()).values()
            params.update(section["ros__parameters"])
        elif flag == "--params-file":
            files.append(value)
        else:
            raise AssertionError(f"unexpected {flag} {value} in {command}")
    return name, namespace, files, params, remaps


def _as_read(node) -> tuple:
    """The same of a node the project's reader reads (each value as the node reads it: YAML)."""
    import yaml

    return (node.name, node.namespace, list(node.param_files),
            {name: yaml.safe_load(value) for name, value in node.params}, list(node.remaps))


def _alive(proc: psutil.Process) -> bool:
    """True if ``proc`` (the very process, not a reuse of its pid) runs and is not a zombie."""
    try:
        return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _left_in_group(pgid: int) -> list:
    """Processes (other than zombies) still in process group ``pgid``."""
    left = []
    for proc in psutil.process_iter(["pid", "status", "cmdline"]):
        try:
            if os.getpgid(proc.pid) == pgid and proc.info["status"] != psutil.STATUS_ZOMBIE:
                left.append(f"{proc.pid}: {' '.join(proc.info['cmdline'] or [])[:160]}")
        except (ProcessLookupError, psutil.NoSuchProcess):
            continue
    return left


# Lockstep: the whole stack of the defaults, recording. Realtime: the 1 kHz loop alone
# (record:=false markers:=false), as a host loaded past the realtime floor answers too few
# states in time and the designed gains go unstable; it reruns up to twice, as the other
# realtime tests on 2 shared cores.
CASES = [pytest.param("lockstep", "", True, id="lockstep-recorded"),
         pytest.param("realtime", "/arm1", False, id="realtime-arm1", marks=pytest.mark.flaky(reruns=2))]


@pytest.mark.slow
@pytest.mark.timeout(180)
@pytest.mark.parametrize("mode, namespace, record", CASES)
def test_the_stack_runs_and_stops_cleanly_under_ros2_launch(genuine_launch, ros_env, ros_node, sysh, tmp_path,
                                                              request, mode, namespace, record):
    arguments = [f"mode:={mode}"]
    arguments += [f"bag:={tmp_path / 'run.mcap'}"] if record else ["record:=false", "markers:=false"]
    arguments += [f"namespace:={namespace}"] if namespace else []
    read = load_launch(stack_launch_file(), dict(a.split(":=", 1) for a in arguments))
    expected = sorted((n.package, n.executable) for n in read)

    node = ros_node.node
    states, statuses = [], []
    node.create_subscription(JointState, f"{namespace}/joint_states", states.append, qos.JOINT_STATES)
    node.create_subscription(DiagnosticStatus, f"{namespace}/planner_status", statuses.append, qos.PLANNER_STATUS)
    goal_pub = node.create_publisher(JointTrajectoryPoint, f"{namespace}/joint_goal", qos.JOINT_GOAL)

    with process_group({**ros_env, **genuine_launch}, tmp_path / "logs", request) as group:
        launch = _launch(group, *arguments, name=f"launch_{mode}")
        assert ros_node.spin_until(lambda: states or not launch.running, 90.0), "no joint_states within 90 s"
        assert launch.running, f"launch exited ({launch.popen.returncode}):\n{launch.log_text()[-3000:]}"
        # The same executables, names, namespaces, parameters and remaps as the project's
        # reader reads from the file.
        started = _started(launch)
        assert sorted(started.values()) == expected, launch.log_text()[-3000:]
        as_started = sorted(_as_started(proc.cmdline()) for proc in started)
        assert as_started == sorted(_as_read(n) for n in read)
        sysh.wait_pipeline(ros_node, namespace)

        # A goal inside the joint limits, far from a hard stop, from where the arm is.
        params = load_params()
        names = list(states[-1].name)
        start = np.array([states[-1].position[names.index(j)] for j in JOINT_NAMES])
        goal = start.copy()
        goal[GOAL_JOINT] = GOAL_VALUE
        margin = np.minimum(goal - params.q_min, params.q_max - goal)
        assert margin.min() > 0.2 and abs(goal[GOAL_JOINT] - start[GOAL_JOINT]) > 0.2, (start, goal)
        goal_pub.publish(JointTrajectoryPoint(positions=[float(v) for v in goal]))
        assert ros_node.spin_until(lambda: statuses, 30.0), "no planner_status"
        assert statuses[0].level == DiagnosticStatus.OK, statuses[0].message

        def position(msg):
            return np.array([msg.position[list(msg.name).index(j)] for j in JOINT_NAMES])

        arrived = lambda: np.abs(position(states[-1]) - goal).max() < TRACKING_TOLERANCE  # noqa: E731
        assert ros_node.spin_until(arrived, 60.0), f"the arm at {position(states[-1])}, goal {goal}"
        # The stack's planner drives the controller's action: the goal's result comes from it.
        assert ros_node.spin_until(lambda: len(statuses) >= 2, 30.0), [s.message for s in statuses]
        assert statuses[1].message == "succeeded", statuses[1].message
        assert all(_alive(proc) for proc in started), launch.log_text()[-3000:]

        # Ctrl-C in a terminal: SIGINT to launch's process group (launch and what it started).
        os.killpg(launch.popen.pid, signal.SIGINT)
        code = launch.popen.wait(timeout=2 * (SIGTERM_TIMEOUT + SIGKILL_TIMEOUT))
        log = launch.log_text()
        left = [f"{p.pid} {started[p]}" for p in started if _alive(p)]
        assert not left, f"left running after launch exited: {left}\n{log[-3000:]}"
        assert not _left_in_group(launch.popen.pid)
        assert code == 0, log[-3000:]
        # Each process ended, cleanly on the SIGINT or killed by launch's SIGTERM, never SIGKILL.
        ended = log.count("process has finished cleanly") + log.count("exit code -15,")
        assert ended == len(started) and "'SIGKILL'" not in log, log[-3000:]

    if record:
        # The recorder ended on the SIGINT with its bag complete (rosbags reads its summary),
        # holding the goal, its plan (planned_trajectory, the goal the controller accepted), the
        # planner's answer and the controller's result, and the arm arrived (its last state, as seen above).
        from rosbags.highlevel import AnyReader

        with AnyReader([tmp_path / "run.mcap"]) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            (states_conn,) = [c for c in reader.connections if c.topic == f"{namespace}/joint_states"]
            *_, (_, _, last) = reader.messages(connections=[states_conn])
            last = reader.deserialize(last, states_conn.msgtype)
        assert counts.get(f"{namespace}/joint_goal") == 1 and counts.get(f"{namespace}/planned_trajectory") == 1, counts
        assert counts.get(f"{namespace}/planner_status") == 2, counts
        assert not counts.get(f"{namespace}/joint_trajectory"), counts
        assert np.abs(position(last) - goal).max() < TRACKING_TOLERANCE, (position(last), goal)


@pytest.mark.slow
@pytest.mark.timeout(60)
def test_a_launch_failing_at_start_leaves_no_process(genuine_launch, ros_env, tmp_path, request):
    """robot_state_publisher:=true where its package is missing: launch fails (exit 1) and has
    started nothing that outlives it."""
    if package_installed("robot_state_publisher"):
        pytest.skip("robot_state_publisher is installed here: the launch does not fail")
    with process_group({**ros_env, **genuine_launch}, tmp_path / "logs", request) as group:
        launch = _launch(group, "record:=false", "robot_state_publisher:=true", name="launch_missing_package")
        code = launch.popen.wait(timeout=30)
        log = launch.log_text()
        assert code == 1 and "package 'robot_state_publisher' not found" in log, log[-3000:]
        # A process whose start was under way when launch failed starts after it exits: watch
        # the group a while.
        left, deadline = [], time.monotonic() + WATCH_AFTER_FAILURE
        while not left and time.monotonic() < deadline:
            left = _left_in_group(launch.popen.pid)
            time.sleep(0.1)
        assert not left, "left running after launch failed:\n" + "\n".join(left) + f"\n{log[-3000:]}"
