"""Faults on the running stack: a controller killed mid-motion, a flood of malformed messages.

Every node runs as its own process (fixture ``processes``: all ended at teardown) on the
test's own ROS_DOMAIN_ID; the test talks to them only through their topics.
"""

import math
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cea_arm_model import load_params
from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros import qos
from cea_arm_ros.messages import duration_from_seconds, seconds_to_ns, time_from_ns, to_seconds
from cea_arm_ros.diagnostics import status_values

JOINTS = [f"joint{k}" for k in range(1, 7)]


class Observer:
    """The probe's view of one arm: newest states, statuses, clock."""

    def __init__(self, probe, with_states=True):
        self.states = []  # (wall [s], stamp [s], q (6,), qdot (6,))
        self.statuses = []
        self.clock = None
        node = probe.node
        if with_states:
            node.create_subscription(JointState, "/joint_states", self._on_state, qos.with_depth(qos.JOINT_STATES, 100))
        node.create_subscription(DiagnosticStatus, "/planner_status", self.statuses.append, qos.PLANNER_STATUS)
        # best effort: the simulator's /clock QoS (a reliable reader would not match)
        node.create_subscription(Clock, "/clock", self._on_clock, qos.with_depth(qos.CLOCK, 10))
        self.goal_pub = node.create_publisher(JointTrajectoryPoint, "/joint_goal", qos.JOINT_GOAL)

    def _on_state(self, msg):
        if list(msg.name) == JOINTS and len(msg.position) == 6 and len(msg.velocity) == 6:
            self.states.append((time.monotonic(), to_seconds(msg.header.stamp),
                                np.array(msg.position), np.array(msg.velocity)))

    def _on_clock(self, msg):
        self.clock = to_seconds(msg.clock)

    def send_goal(self, q, duration):
        self.goal_pub.publish(JointTrajectoryPoint(positions=[float(v) for v in q],
                                                   time_from_start=duration_from_seconds(duration)))


def _start_recorder(processes, path):
    return processes.start("cea_arm_bag", "recorder",
                           ["--ros-args", "-p", "use_sim_time:=true", "-p", f"output:={path}"])


def _wait_ok(probe, obs, n_before, timeout=30.0):
    assert probe.spin_until(lambda: len(obs.statuses) > n_before, timeout), "no planner_status"
    status = obs.statuses[n_before]
    assert status.level == DiagnosticStatus.OK, status.message
    return status


@pytest.mark.slow
@pytest.mark.timeout(180)
# Realtime on 2 shared cores: about one run in four sees a late period (brakes for a period,
# or a stalled state stream); a rerun keeps the check meaningful without hiding a real
# failure (a broken brake or a crashed node fails every run).
@pytest.mark.flaky(reruns=2)
def test_controller_killed_mid_motion_realtime_brakes(processes, ros_node, tmp_path, sysh):
    rep = load_report_scenario()
    bag_path = tmp_path / "killed.mcap"
    recorder = _start_recorder(processes, bag_path)
    procs = sysh.start_stack(processes, mode="realtime")
    obs = Observer(ros_node)
    sysh.wait_nodes(ros_node, {"/cea_arm_sim", "/cea_arm_controller", "/cea_arm_planner", "/cea_arm_recorder"},
                    60.0, processes)
    assert ros_node.spin_until(lambda: len(obs.states) > 200, 60.0), "no joint_states"
    sysh.wait_pipeline(ros_node)
    obs.send_goal(rep.q_df, 1.0)
    _wait_ok(ros_node, obs, 0)
    ros_node.spin(0.3)  # mid-motion
    procs["controller"].popen.send_signal(signal.SIGKILL)
    procs["controller"].popen.wait(timeout=10)
    t_kill = time.monotonic()
    moving = [s for s in obs.states if s[0] < t_kill]
    # Moving just before the kill (in realtime on a loaded machine a late command can brake a
    # period or two, so look at the last 0.3 s, not only at the last state).
    recent = [s for s in moving if s[0] > t_kill - 0.3]
    assert max(np.abs(s[3]).max() for s in recent) > 0.1, "the arm was not moving when the controller was killed"
    ros_node.spin(1.5)

    # The simulator keeps publishing; after command_timeout (0.1 s) the brakes hold every joint.
    held = [s for s in obs.states if s[0] > t_kill + 0.5]
    assert len(held) > 200, f"only {len(held)} states in the second after the kill"
    qdot = np.array([s[3] for s in held])
    q = np.array([s[2] for s in held])
    assert np.abs(qdot).max() == 0.0, "braked joints must have zero velocity"
    assert np.abs(q - q[0]).max() < 1e-12, "braked joints must not move"
    assert "brakes engaged" in procs["sim"].log_text()
    for name in ("sim", "planner"):
        assert procs[name].running, f"{name} died after the controller was killed"
    assert recorder.running
    t_last = held[-1][1]

    assert processes.stop(recorder, timeout=15.0) == 0
    bag = sysh.read_bag(bag_path)
    t_bag, _ = sysh.joint_rows(bag["/joint_states"])
    assert t_bag[-1] >= t_last - 0.2, "the recorder stopped recording when the controller died"
    assert len(bag["/joint_states"]) > 1000
    for name in ("sim", "planner"):
        assert processes.stop(procs[name], timeout=15.0) == 0, f"{name} did not exit cleanly on SIGINT"


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_controller_killed_lockstep_brakes_and_advances(processes, ros_node, tmp_path, sysh):
    bag_path = tmp_path / "killed_lockstep.mcap"
    recorder = _start_recorder(processes, bag_path)
    procs = sysh.start_stack(processes, mode="lockstep", sim_args=["-p", "lockstep_timeout:=0.05"],
                             with_planner=False)
    obs = Observer(ros_node, with_states=False)
    sysh.wait_nodes(ros_node, {"/cea_arm_sim", "/cea_arm_controller", "/cea_arm_recorder"}, 60.0, processes)
    # The kill comes once the recorder follows both streams (its discovery can take seconds).
    sysh.wait_recording(ros_node, ["/joint_states", "/effort_commands"], 90.0)
    assert ros_node.spin_until(lambda: obs.clock is not None and obs.clock > 0.5, 90.0), "lockstep never ran"
    procs["controller"].popen.send_signal(signal.SIGKILL)
    procs["controller"].popen.wait(timeout=10)
    t_kill = obs.clock
    ros_node.spin(2.0)
    # Without a controller each period waits lockstep_timeout (0.05 s) and then advances,
    # braked (as realtime mode after command_timeout), not with the last torque again.
    assert obs.clock > t_kill + 0.005, f"simulated time stuck at {obs.clock} s after the kill at {t_kill} s"
    assert "lockstep: no effort_commands" in procs["sim"].log_text()
    assert "brakes engaged for the period" in procs["sim"].log_text()
    assert procs["sim"].running
    assert processes.stop(recorder, timeout=15.0) == 0
    bag = sysh.read_bag(bag_path)
    t_bag, q_bag = sysh.joint_rows(bag["/joint_states"])
    assert t_bag[-1] > t_kill, "the recorder missed the states after the kill"
    # The simulator's own count of the periods it answered: its status once it has timed out.
    # (The bag's last command is not that count: a recorder that matched the controller late
    # is still receiving its transient-local history when the SIGKILL comes, and a dead
    # writer cannot send the rest; src/cea_arm_bag/doc/recorder.md, "Losses".)
    sim_values = [status_values(status)
                  for _, msg in bag["/diagnostics"] for status in msg.status
                  if status.name == "/cea_arm_sim: simulation"]
    timed_out = [v for v in sim_values if int(v["lockstep_timeouts"]) > 0]
    assert timed_out, f"no simulator status after the kill in {len(sim_values)} recorded"
    answered = int(timed_out[-1]["commands_accepted"])  # commands stamped 0 .. answered - 1 periods
    t_cmd, _ = sysh.joint_rows(bag["/effort_commands"], "effort")
    assert len(t_cmd) and t_cmd[-1] <= (answered - 1) * 1e-3 + 1e-9, "a recorded command the simulator did not count"
    after = t_bag > answered * 1e-3 + 0.0005  # states that end an unanswered period
    assert after.sum() > 5, f"only {after.sum()} states recorded after the last answered period"
    _, qdot_bag = sysh.joint_rows(bag["/joint_states"], "velocity")
    _, tau_bag = sysh.joint_rows(bag["/joint_states"], "effort")
    assert not qdot_bag[after].any() and not tau_bag[after].any(), "unanswered periods were not braked"
    np.testing.assert_array_equal(q_bag[after], np.broadcast_to(q_bag[after][0], q_bag[after].shape))
    last_answered = np.isclose(t_bag, answered * 1e-3, atol=1e-6)
    assert last_answered.sum() == 1 and tau_bag[last_answered].any(), \
        "the state that ends the last answered period does not carry the controller's torque"
    assert processes.stop(procs["sim"], timeout=15.0) == 0


def _bad_states():
    nan = [math.nan] * 6
    return [
        JointState(name=["a", "b", "c", "d", "e", "f"], position=[0.0] * 6, velocity=[0.0] * 6, effort=[0.0] * 6),
        JointState(name=JOINTS[:5], position=[0.0] * 5, velocity=[0.0] * 5, effort=[0.0] * 5),
        JointState(name=JOINTS, position=nan, velocity=nan, effort=nan),
        JointState(name=JOINTS, position=[math.inf] * 6, velocity=[0.0] * 6, effort=[-math.inf] * 6),
        JointState(name=JOINTS, position=[0.0] * 3, velocity=[], effort=[1.0] * 2),
        JointState(name=JOINTS[:1] * 6, position=[0.0] * 6, velocity=[0.0] * 6, effort=[0.0] * 6),
        JointState(),
    ]


def _bad_trajectories(params):
    def traj(names, points):
        return JointTrajectory(joint_names=names, points=points)

    def pt(q, t):
        return JointTrajectoryPoint(positions=[float(v) for v in q], time_from_start=duration_from_seconds(t))

    mid = (params.q_min + params.q_max) / 2
    outside = mid.copy()
    outside[1] = params.q_max[1] + 0.5
    return [
        traj(["x"] + JOINTS[1:], [pt(mid, 1.0)]),
        traj(JOINTS[:5], [pt(mid[:5], 1.0)]),
        traj(JOINTS[:5] + ["joint1"], [pt(mid, 1.0)]),
        traj(JOINTS, [pt(mid, 1.0), pt(mid, 0.5)]),
        traj(JOINTS, [pt(mid, 1.0), pt(mid, 1.0)]),
        traj(JOINTS, [pt([math.nan] * 6, 1.0)]),
        traj(JOINTS, [pt(outside, 1.0)]),
        traj(JOINTS, [pt(mid[:3], 1.0)]),
    ]  # not one without points: that is a stop (the controller README)


def _bad_goals(params):
    mid = (params.q_min + params.q_max) / 2
    outside = mid.copy()
    outside[4] = params.q_min[4] - 0.3
    return [
        JointTrajectoryPoint(positions=[0.0] * 5, time_from_start=duration_from_seconds(1.0)),
        JointTrajectoryPoint(positions=[math.nan] * 6, time_from_start=duration_from_seconds(1.0)),
        JointTrajectoryPoint(positions=[float(v) for v in outside], time_from_start=duration_from_seconds(1.0)),
        JointTrajectoryPoint(positions=[math.inf] + [0.0] * 5, time_from_start=duration_from_seconds(1.0)),
        JointTrajectoryPoint(positions=[], time_from_start=duration_from_seconds(0.0)),
    ]


def _bad_points():
    """Cartesian goals the planner must refuse: NaN, infinite, out of reach, a foreign frame."""
    out = []
    cases = ((math.nan, 0.0, 1.0, "base"), (10.0, 10.0, 10.0, "base"), (0.0, 0.0, math.inf, ""),
             (0.0, 0.0, 2.5, "base"), (0.64, -0.10, 1.14, "camera_link"))
    for x, y, z, frame in cases:
        m = PointStamped()
        m.header.frame_id = frame
        m.point.x, m.point.y, m.point.z = x, y, z
        out.append(m)
    return out


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_malformed_flood_nodes_stay_up_and_keep_last_good_command(processes, ros_node, sysh):
    params = load_params()
    rep = load_report_scenario()
    procs = sysh.start_stack(processes, mode="lockstep")
    obs = Observer(ros_node, with_states=False)
    node = ros_node.node
    sysh.wait_nodes(ros_node, {"/cea_arm_sim", "/cea_arm_controller", "/cea_arm_planner"}, 60.0, processes)
    assert ros_node.spin_until(lambda: obs.clock is not None and obs.clock > 0.1, 90.0), "lockstep never ran"
    # The flood's writers come once the controller commands: a writer on effort_commands before its
    # first state would make it stay passive (one commander per arm); its commands are then refused
    # as another writer's.
    pubs = {
        "effort_commands": node.create_publisher(JointState, "/effort_commands",
                                                 qos.with_depth(qos.EFFORT_COMMANDS, 100)),
        "joint_states": node.create_publisher(JointState, "/joint_states", qos.with_depth(qos.JOINT_STATES, 100)),
        "joint_trajectory": node.create_publisher(JointTrajectory, "/joint_trajectory",
                                                  qos.with_depth(qos.JOINT_TRAJECTORY, 100)),
        "joint_goal": node.create_publisher(JointTrajectoryPoint, "/joint_goal", qos.with_depth(qos.JOINT_GOAL, 100)),
        "cartesian_goal": node.create_publisher(PointStamped, "/cartesian_goal",
                                                qos.with_depth(qos.CARTESIAN_GOAL, 100)),
    }
    states = []
    node.create_subscription(JointState, "/joint_states",
                             lambda m: states.append(m) if list(m.name) == JOINTS and len(m.position) == 6 else None,
                             10)
    sysh.wait_pipeline(ros_node)

    # A good, slow goal; then the flood while the arm moves.
    obs.send_goal(rep.q_df, 2.0)
    _wait_ok(ros_node, obs, 0)
    n_ok = len(obs.statuses)
    t_good = obs.clock
    bad_goals, bad_points = _bad_goals(params), _bad_points()
    for rnd in range(5):
        stamp = time_from_ns(seconds_to_ns(obs.clock))
        for msg in _bad_states():
            msg.header.stamp = stamp
            pubs["effort_commands"].publish(msg)
            pubs["joint_states"].publish(msg)
        for msg in _bad_trajectories(params):
            pubs["joint_trajectory"].publish(msg)
        for msg in bad_goals:
            pubs["joint_goal"].publish(msg)
        for msg in bad_points:
            pubs["cartesian_goal"].publish(msg)
        ros_node.spin(0.2)
    for name, proc in procs.items():
        assert proc.running, f"{name} died during the flood:\n{proc.log_text()[-3000:]}"
    # Every bad goal gets an ERROR status with a reason; none is taken as a plan (the good goal's
    # result, from the controller's action, is not an answer to a bad goal).
    def answers():
        return [s for s in obs.statuses[n_ok:] if status_values(s).get("phase") != "result"]

    assert ros_node.spin_until(
        lambda: len(answers()) >= 5 * (len(bad_goals) + len(bad_points)), 60.0), \
        f"only {len(answers())} statuses for {5 * (len(bad_goals) + len(bad_points))} bad goals"
    flood_statuses = answers()
    assert all(s.level == DiagnosticStatus.ERROR and s.message for s in flood_statuses), \
        [s.message for s in flood_statuses if s.level != DiagnosticStatus.ERROR]

    # The good motion still completes: the arm ends at q_df.
    assert ros_node.spin_until(lambda: obs.clock is not None and obs.clock > t_good + 2.5, 120.0)
    n = len(states)
    assert ros_node.spin_until(lambda: len(states) > n, 10.0)
    q_end = np.array(states[-1].position)
    assert np.abs(q_end - rep.q_df).max() < 1e-3, f"arm at {q_end}, the last good goal was {rep.q_df}"
    # The bad joint_trajectory messages were refused without preempting the good goal: it succeeded.
    assert ros_node.spin_until(lambda: [s for s in obs.statuses if status_values(s).get("phase") == "result"], 20.0)
    (result,) = [s for s in obs.statuses if status_values(s).get("phase") == "result"]
    assert result.message == "succeeded" and status_values(result)["goal"] == "1", result.message
    for name, proc in procs.items():
        assert proc.running, f"{name} died after the flood"
        assert processes.stop(proc, timeout=15.0) == 0, f"{name} did not exit cleanly"
    assert "refused" in procs["sim"].log_text()


#: A node must have exited this long after its SIGINT [s] (wall).
EXIT_WITHIN = 2.0
#: The last line each node logs on its way out (its destroy_node), and a line that says it is up.
SHUTDOWN_LINES = {"sim": "diagnostics: t=", "planner": "goals received", "recorder": "closed "}
READY_LINES = {"sim": "mode=", "planner": "tracking constraint", "recorder": "recording /joint_states",
               "controller": "ready:"}


@pytest.mark.slow
@pytest.mark.timeout(240)
# Tried again, as the other timing tests on 2 shared cores: a fresh-clone run once saw two
# survivors exit in 2.2 s together (0.1-0.4 s alone, same code); a slow exit fails every try.
@pytest.mark.flaky(reruns=2)
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_survivors_stop_on_sigint_after_peers_were_killed(processes, ros_node, tmp_path, sysh, mode):
    """Recorder, controller and planner SIGKILLed in turn, the others running on (each kill
    leaves dead readers and writers that the survivors' DDS still serves for the 20 s of the
    dead participant's lease); then SIGINT to every node left, all at once: each exits with
    status 0 within EXIT_WITHIN, its log complete to its shutdown line. A second recorder and
    a second planner started with the stack are survivors of every kill with the simulator."""
    procs = {"recorder": _start_recorder(processes, tmp_path / "killed.mcap")}
    procs["recorder_b"] = processes.start("cea_arm_bag", "recorder", [
        "--ros-args", "-r", "__node:=cea_arm_recorder_b", "-p", "use_sim_time:=true",
        "-p", f"output:={tmp_path / 'survivor.mcap'}"], name="recorder_b")
    procs["planner_b"] = processes.start("cea_arm_planner", "planner", [
        "--ros-args", "-r", "__node:=cea_arm_planner_b", "-p", "use_sim_time:=true"], name="planner_b")
    procs.update(sysh.start_stack(processes, mode=mode))
    obs = Observer(ros_node, with_states=False)
    for name, proc in procs.items():
        assert ros_node.spin_until(lambda: READY_LINES[name.split("_")[0]] in proc.log_text() or not proc.running,
                                   90.0), f"{name} never came up:\n{proc.log_text()[-2000:]}"
        assert proc.running, f"{name} exited at start:\n{proc.log_text()[-2000:]}"
    sysh.wait_recording(ros_node, ["/joint_states", "/effort_commands"], 90.0)
    assert ros_node.spin_until(lambda: obs.clock is not None and obs.clock > 0.5, 90.0), "the simulator never ran"

    for victim in ("recorder", "controller", "planner"):
        procs[victim].popen.send_signal(signal.SIGKILL)
        procs[victim].popen.wait(timeout=10)
        t_clock = obs.clock
        ros_node.spin(1.0)
        survivors = {n: p for n, p in procs.items() if p.popen.returncode is None}
        dead = [n for n, p in survivors.items() if not p.running]
        assert not dead, f"{dead} died after {victim} was killed"
        # Without the controller the lockstep simulator advances one braked period per
        # lockstep_timeout (1 s): a window of 1 s may hold none, so wait up to three.
        assert ros_node.spin_until(lambda: obs.clock > t_clock, 3.0), \
            f"simulated time stuck at {obs.clock} s after {victim} was killed"

    survivors = {n: p for n, p in procs.items() if p.popen.returncode is None}
    assert set(survivors) == {"sim", "recorder_b", "planner_b"}
    for proc in survivors.values():
        proc.popen.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    took = {}
    while len(took) < len(survivors) and time.monotonic() < t0 + 15.0:
        for name, proc in survivors.items():
            if name not in took and proc.popen.poll() is not None:
                took[name] = time.monotonic() - t0
        time.sleep(0.005)
    print(f"{mode}: exit times after SIGINT [s]: " + ", ".join(f"{n} {t:.3f}" for n, t in sorted(took.items())))
    late = {n: took.get(n) for n in survivors if took.get(n) is None or took[n] > EXIT_WITHIN}
    assert not late, f"exit times [s] over {EXIT_WITHIN} s (None: still running after 15 s): {late}; all: {took}"
    for name, proc in survivors.items():
        assert proc.popen.returncode == 0, f"{name} exited with {proc.popen.returncode}:\n{proc.log_text()[-2000:]}"
        assert SHUTDOWN_LINES[name.split("_")[0]] in proc.log_text(), f"{name}'s log is cut:\n{proc.log_text()[-2000:]}"
