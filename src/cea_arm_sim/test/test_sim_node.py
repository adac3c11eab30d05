"""Topic-based tests of the ``sim`` node: it runs as its own process on the test's domain."""

import re
import sys

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from cea_arm_model import gravity_torque, load_params, rk4_step
from cea_arm_ros import qos
from cea_arm_ros.diagnostics import status_values
from cea_arm_ros.messages import time_from_ns, to_ns

PARAMS = load_params()
NAMES = list(PARAMS.joint_names)
Q_DI = np.array([-1.0, 0.0, -1.0, -1.0, -1.0, -1.0])   # the report's q_di (doc/robot.md)
MS = 1_000_000
pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]


def stamp_ns(msg) -> int:
    return to_ns(msg.header.stamp)


class Controller:
    """Test-side controller: records joint_states (first copy of each stamp) and answers.

    ``answer(msg) -> list of (names, efforts, stamp_ns)`` commands to send for a state
    (None: do not answer).
    """

    def __init__(self, probe, answer=None, depth=10000):
        self.probe, self.answer = probe, answer
        self.states = {}                 # stamp [ns] -> (q, qdot, effort)
        self.pub = probe.node.create_publisher(JointState, "effort_commands", qos.EFFORT_COMMANDS)
        # Default: deep enough that a test process starved of CPU still gets every state of a
        # run (the sim's writer keeps qos.RECORDED_HISTORY for repair). A realtime test that
        # must answer the newest states passes a shallow depth: its reader then drops what it
        # could not take in time instead of working through a backlog.
        probe.node.create_subscription(JointState, "joint_states", self._on_state,
                                       qos.with_depth(qos.JOINT_STATES, depth))

    def _on_state(self, msg):
        t = stamp_ns(msg)
        if t not in self.states:
            self.states[t] = tuple(np.array(x, dtype=float) for x in (msg.position, msg.velocity, msg.effort))
        if self.answer is not None:
            for names, efforts, stamp in self.answer(msg) or ():
                self.send(names, efforts, stamp)

    def send(self, names, efforts, stamp):
        cmd = JointState()
        cmd.name = list(names)
        cmd.effort = [float(e) for e in efforts]
        cmd.header.stamp = time_from_ns(int(stamp))
        self.pub.publish(cmd)

    def latest(self):
        return max(self.states) if self.states else -1

    def wait_until(self, t_ns, timeout=60.0):
        assert self.probe.spin_until(lambda: self.latest() >= t_ns, timeout), \
            f"joint_states reached only {self.latest()} ns, wanted {t_ns} ns"

    def positions(self, upto_ns):
        return np.array([self.states[t][0] for t in range(0, upto_ns + 1, MS)])


def gravity_answer(offset=np.zeros(6)):
    def answer(msg):
        return [(NAMES, gravity_torque(PARAMS, np.array(msg.position)) + offset, stamp_ns(msg))]
    return answer


def start_sim(processes, *params):
    args = ["--ros-args"] + [x for p in params for x in ("-p", p)]
    return processes.start("cea_arm_sim", "sim", args)


def diagnostics(proc, processes):
    processes.stop(proc)
    lines = [x for x in proc.log_text().splitlines() if "diagnostics:" in x]
    assert lines, proc.log_text()[-2000:]
    return lines[-1]


def test_gravity_responder_process_keeps_arm_still(processes, ros_node):
    watcher = Controller(ros_node)
    sim = start_sim(processes, "mode:=lockstep")
    watcher.wait_until(0)                  # the first state is re-sent until answered: we hear it
    processes.start_command([sys.executable, "-m", "cea_arm_control.gravity_responder"], name="responder")
    watcher.wait_until(1000 * MS, timeout=120.0)
    q = watcher.positions(1000 * MS)
    drift = np.abs(q - Q_DI).max()
    assert drift < 1e-6, f"drift {drift} rad over 1 s"
    assert "lockstep timeouts 0" in diagnostics(sim, processes)


def test_zero_torque_from_rest_matches_offline_rk4(processes, ros_node):
    ctl = Controller(ros_node, lambda m: [(NAMES, np.zeros(6), stamp_ns(m))])
    start_sim(processes, "mode:=lockstep", "physics_step:=0.0001", "publish_rate:=1000.0")
    periods = 300
    ctl.wait_until(periods * MS)
    q, qdot = Q_DI.copy(), np.zeros(6)
    expected = [q]
    for _ in range(periods):
        for _ in range(10):
            q, qdot = rk4_step(PARAMS, q, qdot, np.zeros(6), 1e-4)
        expected.append(q)
    expected = np.array(expected)
    assert np.all(expected >= PARAMS.q_min) and np.all(expected <= PARAMS.q_max)   # no hard stop involved
    assert np.abs(expected[-1] - Q_DI).max() > 1e-3                               # the arm really falls
    err = np.abs(ctl.positions(periods * MS) - expected).max()
    assert err < 1e-9, f"sim vs offline RK4: {err} rad"


def test_two_lockstep_runs_identical(processes, ros_node):
    offset = "effort_offset:=[5.0, -5.0, 3.0, 1.0, -1.0, 0.5]"
    runs = []
    for run in range(2):
        watcher = Controller(ros_node)
        sim = start_sim(processes, "mode:=lockstep")
        watcher.wait_until(0)
        responder = processes.start_command(
            [sys.executable, "-m", "cea_arm_control.gravity_responder", "--ros-args", "-p", offset],
            name=f"responder{run}")
        watcher.wait_until(400 * MS)
        processes.stop(responder)
        processes.stop(sim)
        runs.append(np.array([np.concatenate(watcher.states[t]) for t in range(0, 400 * MS + 1, MS)]))
    assert np.abs(runs[0][-1, :6] - Q_DI).max() > 1e-4      # the arm moved
    np.testing.assert_array_equal(runs[0], runs[1])


def test_bad_commands_refused_and_node_keeps_publishing(processes, ros_node):
    g = gravity_torque(PARAMS, Q_DI)
    bad = [
        (NAMES[:5] + ["elbow"], g),
        (NAMES[:5], g[:5]),
        (NAMES + ["joint1"], np.append(g, 0.0)),
        (NAMES, g[:5]),
        (NAMES, np.where(np.arange(6) == 2, np.nan, g)),
        (NAMES, np.where(np.arange(6) == 3, np.inf, g)),
    ]
    rev = NAMES[::-1]

    def answer(msg):
        t = stamp_ns(msg)
        tau = gravity_torque(PARAMS, np.array(msg.position))
        good = (rev, tau[::-1], t)              # reversed names: reordered by name
        k = t // MS
        if 10 <= k < 10 + len(bad):
            names, efforts = bad[k - 10]
            return [(names, efforts, t), good]
        if k == 30:
            return [(NAMES, tau, t - MS), (NAMES, tau, t + MS), good]   # stale, future, good
        return [good]

    ctl = Controller(ros_node, answer)
    sim = start_sim(processes, "mode:=lockstep")
    ctl.wait_until(200 * MS)
    drift = np.abs(ctl.positions(200 * MS) - Q_DI).max()
    assert drift < 1e-6, "reordered commands were not applied by name"
    log = sim.log_text()
    for kind in ("unknown joint names", "missing joints", "repeated joint names", "wrong lengths",
                 "non-finite effort", "stale stamp", "future stamp"):
        assert f"effort_commands refused: {kind}" in log, f"no refusal logged for {kind}:\n{log[-3000:]}"
    assert sim.running
    line = diagnostics(sim, processes)
    assert "'non-finite effort': 2" in line
    assert "lockstep timeouts 0" in line


def test_reset_and_saturation(processes, ros_node):
    push = np.zeros(6)
    push[1] = 3 * PARAMS.torque_limit[1]
    ctl = Controller(ros_node, gravity_answer(push))
    sim = start_sim(processes, "mode:=lockstep")
    ctl.wait_until(50 * MS)
    expected = gravity_torque(PARAMS, ctl.states[50 * MS][0]).copy()
    expected[1] = PARAMS.torque_limit[1]
    ctl.wait_until(51 * MS)
    np.testing.assert_allclose(ctl.states[51 * MS][2], np.minimum(expected, PARAMS.torque_limit), rtol=0, atol=0)
    assert np.abs(ctl.states[50 * MS][0] - Q_DI).max() > 1e-3          # the push moved the arm

    client = ros_node.node.create_client(Trigger, "/cea_arm_sim/reset")
    assert client.wait_for_service(timeout_sec=30.0)
    future = client.call_async(Trigger.Request())
    assert ros_node.spin_until(future.done, 30.0)
    assert future.result().success
    t_call = ctl.latest()
    ctl.wait_until(t_call + 5 * MS)
    after = [t for t in sorted(ctl.states) if t > t_call - 5 * MS
             and np.array_equal(ctl.states[t][0], Q_DI) and not ctl.states[t][1].any()]
    assert after, "no state equal to the initial state after ~/reset"
    assert re.search(r"saturated at the torque limits on \['joint2'\]", sim.log_text())
    line = diagnostics(sim, processes)
    m = re.search(r"saturated commands (\d+) \(per joint \[0, (\d+), 0, 0, 0, 0\]\)", line)
    assert m and int(m.group(1)) == int(m.group(2)) > 50


# Realtime on 2 shared cores: when other work loads the machine the simulator misses deadlines
# (bench/bench_sim_realtime.py shows how many) and this test's Python controller falls behind the
# states it reads; a failed run is tried again (a broken brake fails every run).
@pytest.mark.flaky(reruns=2)
def test_realtime_brakes_engage_and_release(processes, ros_node):
    offset = np.array([0.0, 20.0, 0.0, 0.0, 0.0, 0.0])
    talking = {"on": True}
    ctl = Controller(ros_node, lambda m: gravity_answer(offset)(m) if talking["on"] else None, depth=10)
    sim = start_sim(processes, "mode:=realtime", "command_timeout:=0.2")
    ctl.wait_until(0)
    ros_node.spin(0.6)                              # commands flowing: the arm moves
    assert ctl.states[ctl.latest()][1].any()
    engaged = sim.log_text().count("brakes engaged")     # (at start-up, before the first command, too)
    talking["on"] = False
    silent_from = ctl.latest()
    assert ros_node.spin_until(lambda: sim.log_text().count("brakes engaged") > engaged, 20.0)
    # The braked states are found in the data, not by timing: the sim, at its real-time
    # priority, may run well ahead of this test's reader, and answers this test sent late
    # may release the brakes once more before the silence lasts; the newest run of
    # zero-velocity states after the silence must hold the joints.

    def braked_states():
        tail = []
        for t in sorted(ctl.states, reverse=True):
            if t <= silent_from or ctl.states[t][1].any():
                break
            tail.append(ctl.states[t])
        return tail[::-1]

    assert ros_node.spin_until(lambda: len(braked_states()) > 300, 30.0), \
        f"{len(braked_states())} braked states (zero velocity) at the end, after the commands stopped"
    held = braked_states()
    for q, qdot, effort in held:
        np.testing.assert_array_equal(q, held[0][0])
        assert not qdot.any() and not effort.any()
    released = sim.log_text().count("brakes released")
    talking["on"] = True
    assert ros_node.spin_until(lambda: sim.log_text().count("brakes released") > released, 20.0)
    ros_node.spin(0.2)
    assert ctl.states[ctl.latest()][1].any()
    assert "no effort_commands for 0.2 s: brakes engaged" in sim.log_text()


def test_realtime_loop_setup_is_applied_and_logged(processes, ros_node):
    """thread_priority / lock_memory (cea_arm_ros.realtime): what the log says is what the kernel shows."""
    import os

    sim = start_sim(processes, "mode:=realtime", "thread_priority:=20", "lock_memory:=true")
    assert ros_node.spin_until(lambda: "realtime loop: deadlines" in sim.log_text(), 60.0), sim.log_text()[-2000:]
    log = [x for x in sim.log_text().splitlines() if "realtime loop:" in x]
    assert len(log) == 4, log
    pid = sim.popen.pid
    policies = {int(t): os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{pid}/task")}
    if "refused" in log[0]:
        assert os.SCHED_FIFO not in policies.values(), log[0]
    else:
        assert "SCHED_FIFO 20" in log[0], log[0]
        assert set(policies.values()) == {os.SCHED_FIFO}, policies
        assert {os.sched_getparam(t).sched_priority for t in policies} == {20}
    locked_kb = int(next(x for x in open(f"/proc/{pid}/status") if x.startswith("VmLck")).split()[1])
    assert (locked_kb == 0) if "refused" in log[1] else (locked_kb > 0), (log[1], locked_kb)
    assert "clock_nanosleep TIMER_ABSTIME" in log[3]
    line = diagnostics(sim, processes)
    assert "realtime periods" in line


def test_a_priority_outside_sched_fifo_is_refused_at_start_up(processes):
    sim = start_sim(processes, "mode:=realtime", "thread_priority:=150")
    assert sim.popen.wait(timeout=60) == 1
    assert "invalid parameter thread_priority: must be in [0, 99], got 150" in sim.log_text(), sim.log_text()


def test_bad_parameters_stop_the_node_with_a_reason(processes):
    sim = start_sim(processes, "physics_step:=0.0003")
    sim.popen.wait(timeout=60)
    assert sim.popen.returncode != 0
    assert "whole multiple of physics_step" in sim.log_text()
    sim2 = start_sim(processes, "mode:=fast")
    sim2.popen.wait(timeout=60)
    assert "mode: must be one of ['lockstep', 'realtime'], got 'fast'" in sim2.log_text()


def test_a_bad_start_up_value_is_one_log_line_and_exit_1(processes):
    """The policy of every node (cea_arm_ros.parameters): no traceback, the parameter, the value, the rule."""
    # 0 is the declared range's open end: refused by the spec itself, with the range it declares
    sim = start_sim(processes, "publish_rate:=0.0")
    assert sim.popen.wait(timeout=60) == 1
    lines = sim.log_text().strip().splitlines()
    assert len(lines) == 1 and "invalid parameter publish_rate: must be in (0, 1e+09], got 0.0" in lines[0], lines


def test_an_unknown_parameter_is_warned_about_and_run_time_sets_are_checked(processes, ros_node):
    """-p naming no parameter: a warning naming it; at run time a bad value is refused with its reason,
    a read-only one is refused, a good one is taken."""
    from rclpy.parameter_client import AsyncParameterClient

    sim = start_sim(processes, "lockstep_timeout:=2", "publish_rat:=500.0")
    client = AsyncParameterClient(ros_node.node, "cea_arm_sim")
    assert ros_node.spin_until(client.services_are_ready, 60.0), "no parameter services"

    assert ros_node.spin_until(lambda: "unknown parameter 'publish_rat' given with -p" in sim.log_text(), 30.0)
    for name, value, words in (("command_timeout", 0.0, "command_timeout: must be in (0, 1e+09], got 0.0"),
                               ("publish_rate", 500.0, "read-only"),
                               ("initial_positions", [0.0] * 5,
                                "initial_positions: expected shape (6,), got (5,) (5 values for 6 joints)")):
        result = ros_node.set_parameter(client, name, value)
        assert not result.successful and words in result.reason, (name, result.reason)
    assert ros_node.set_parameter(client, "command_timeout", 0.2).successful
    future = client.get_parameters(["lockstep_timeout", "command_timeout"])
    assert ros_node.spin_until(future.done, 20.0)
    assert [v.double_value for v in future.result().values] == [2.0, 0.2]
    assert sim.running


def test_start_subscribers_holds_time_zero_until_enough_listeners(processes, ros_node):
    """With start_subscribers:=2 nothing is published (states or clock) until joint_states has 2 readers."""
    from rosgraph_msgs.msg import Clock

    first, second, clocks = [], [], []
    ros_node.node.create_subscription(JointState, "joint_states", first.append, qos.with_depth(qos.JOINT_STATES, 100))
    ros_node.node.create_subscription(Clock, "/clock", clocks.append, qos.with_depth(qos.CLOCK, 100))
    sim = start_sim(processes, "mode:=realtime", "start_subscribers:=2")
    assert ros_node.spin_until(lambda: "holding time 0" in sim.log_text(), 60.0), sim.log_text()[-2000:]
    ros_node.spin(1.0)
    assert not first and not clocks, f"published with one listener: {len(first)} states, {len(clocks)} clocks"
    ros_node.node.create_subscription(JointState, "joint_states", second.append, qos.with_depth(qos.JOINT_STATES, 100))
    assert ros_node.spin_until(lambda: len(second) > 10, 30.0), sim.log_text()[-2000:]
    assert stamp_ns(first[0]) == 0 and stamp_ns(second[0]) == 0, "the first state is not the one at time 0"


def test_diagnostics_report_counters_with_levels_from_the_threshold_parameters(processes, ros_node):
    """/diagnostics (1 array per diagnostics.period): the counters of the run, by reason and per joint;
    refusals make the status WARN, saturations ERROR (their thresholds set by parameters), and a period
    with neither is OK again."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    statuses = []
    ros_node.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda msg: statuses.extend(s for s in msg.status if s.name == "/cea_arm_sim: simulation"), 100)
    phase = {"push": False, "bad": False}
    push = np.zeros(6)
    push[1] = 3 * PARAMS.torque_limit[1]

    def answer(msg):
        t = stamp_ns(msg)
        tau = gravity_torque(PARAMS, np.array(msg.position))
        out = [(NAMES[:5] + ["elbow"], tau, t)] if phase["bad"] else []
        return out + [(NAMES, tau + (push if phase["push"] else 0.0), t)]

    ctl = Controller(ros_node, answer)
    start_sim(processes, "mode:=lockstep", "diagnostics.period:=0.2",
              "diagnostics.saturations.warn:=0.0", "diagnostics.saturations.error:=1.0")
    ctl.wait_until(10 * MS)
    assert ros_node.spin_until(lambda: statuses, 20.0), "no /diagnostics from the simulator"

    def wait_for(predicate, what):
        n = len(statuses)
        assert ros_node.spin_until(lambda: any(predicate(s) for s in statuses[n:]), 30.0), \
            f"{what}; last: {statuses[-1].message if statuses else None}"
        return next(s for s in statuses[n:] if predicate(s))

    first = wait_for(lambda s: s.level == DiagnosticStatus.OK, "no OK status with a gravity controller")
    v = status_values(first)
    for key in ("simulated_time", "commands_accepted", "refused_commands", "saturations", "saturations.joint2",
                "hard_stop_contacts", "hard_stop_contacts.joint2", "lockstep_timeouts", "missed_deadlines",
                "brakes_engaged", "brake_engagements"):
        assert key in v, f"{key} missing from {sorted(v)}"
    assert v["mode"] == "lockstep" and v["brakes_engaged"] == "false" and float(v["simulated_time"]) > 0
    phase["bad"] = True
    warned = wait_for(lambda s: s.level == DiagnosticStatus.WARN, "refusals did not make it WARN")
    assert "refused_commands +" in warned.message
    assert int(status_values(warned)["refused_commands.unknown joint names"]) > 0
    phase["bad"], phase["push"] = False, True
    failed = wait_for(lambda s: s.level == DiagnosticStatus.ERROR, "saturations did not make it ERROR")
    assert "saturations +" in failed.message and int(status_values(failed)["saturations.joint2"]) > 0
    phase["push"] = False
    ok = wait_for(lambda s: s.level == DiagnosticStatus.OK and int(status_values(s)["saturations"]) > 0,
                  "not OK again once the causes stopped")
    assert int(status_values(ok)["commands_accepted"]) > int(v["commands_accepted"])


def test_hard_stop_warnings_are_throttled_and_counted(processes, ros_node):
    """Joint 2 driven onto its lower hard stop again and again: at most one log line per joint and side every
    2 s, each saying how many contacts so far; all of them counted in the shutdown line."""
    lower, drive = PARAMS.q_min[1], {"up": False}

    def answer(msg):  # joint 2 down onto its lower stop, lifted 5 mrad off it, down again, ...
        t = stamp_ns(msg)
        q = np.array(msg.position)
        if q[1] <= lower + 1e-6:
            drive["up"] = True
        elif q[1] >= lower + 5e-3:
            drive["up"] = False
        tau = gravity_torque(PARAMS, q)
        tau[1] += (1 if drive["up"] else -1) * PARAMS.torque_limit[1]
        return [(NAMES, tau, t)]

    ctl = Controller(ros_node, answer)
    sim = start_sim(processes, "mode:=lockstep")
    ctl.wait_until(3000 * MS, timeout=120.0)
    line = diagnostics(sim, processes)
    contacts = int(re.search(r"hard-stop contacts per joint \[\d+, (\d+),", line).group(1))
    logged = [x for x in sim.log_text().splitlines() if "hit its" in x]
    assert contacts > 2 * len(logged), (contacts, logged)
    assert logged and all(re.search(r"\[\d+ so far\]$", x) for x in logged)
FLOOD = """
import sys, time
import rclpy
from sensor_msgs.msg import JointState
from cea_arm_ros import qos
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node("flood")
pub = node.create_publisher(JointState, "effort_commands", qos.with_depth(qos.EFFORT_COMMANDS, 100))
msg = JointState(name=["a", "b", "c", "d", "e", "f"], effort=[0.0] * 6)
while pub.get_subscription_count() < 1:
    time.sleep(0.01)
print("flooding", flush=True)
start = time.monotonic()
k = 0
while time.monotonic() - start < seconds:
    k += 1
    pub.publish(msg)
    delay = start + k / rate - time.monotonic()
    if delay > 0:
        time.sleep(delay)
print(f"sent {k} in {time.monotonic() - start:.2f} s", flush=True)
"""


# A loaded 2-core machine can stall the simulator past lockstep_timeout with no flood at all;
# a rerun keeps the check meaningful (the old 10-deep queue timed out 4 times in 5 s of flood).
@pytest.mark.flaky(reruns=2)
def test_lockstep_flood_of_bad_commands_causes_no_timeout(processes, ros_node):
    """5 kHz of refused effort_commands beside the responder: no answer pushed out of the
    simulator's queue or delayed behind the flood, so no lockstep timeout; the flood is
    refused and counted."""
    watcher = Controller(ros_node)
    sim = start_sim(processes, "mode:=lockstep")
    watcher.wait_until(0)
    processes.start_command([sys.executable, "-m", "cea_arm_control.gravity_responder"], name="responder")
    watcher.wait_until(100 * MS, timeout=120.0)
    flood = processes.start_command([sys.executable, "-c", FLOOD, "5000", "5"], name="flood")
    assert ros_node.spin_until(lambda: "sent" in flood.log_text(), 60.0), flood.log_text()
    sent = int(re.search(r"sent (\d+)", flood.log_text()).group(1))
    ros_node.spin(0.5)
    line = diagnostics(sim, processes)
    # Not the commander's (the responder's), the flood is refused on its writer, before its bytes are read.
    refused = int(re.search(r"not commanding \{[^}]*'/flood': (\d+)", line).group(1))
    assert refused > 0.9 * sent, f"{refused} of {sent} flood messages refused: {line}"
    assert "lockstep timeouts 0" in line and "refused {}" in line, line


# On a loaded machine a reader can still match after state 0 went out (then it is sent again,
# logged); a rerun keeps the check meaningful: the old start-up (state 0 every 0.1 s until
# answered) repeats it in nearly every run.
@pytest.mark.flaky(reruns=2)
def test_lockstep_start_up_publishes_each_state_once(processes, ros_node):
    """Time 0 waits for the readers (start_subscribers) and a command writer, then goes out
    once: every joint_states and /clock stamp reaches a reader exactly once."""
    from rosgraph_msgs.msg import Clock

    states, clocks = [], []
    ros_node.node.create_subscription(JointState, "joint_states", lambda m: states.append(stamp_ns(m)),
                                      qos.with_depth(qos.JOINT_STATES, 10000))
    ros_node.node.create_subscription(Clock, "/clock", lambda m: clocks.append(to_ns(m.clock)),
                                      qos.with_depth(qos.CLOCK, 10000))
    sim = start_sim(processes, "mode:=lockstep", "start_subscribers:=2")
    assert ros_node.spin_until(lambda: "holding time 0" in sim.log_text(), 60.0), sim.log_text()[-2000:]
    processes.start_command([sys.executable, "-m", "cea_arm_control.gravity_responder"], name="responder")
    assert ros_node.spin_until(lambda: states and max(states) >= 300 * MS, 120.0), sim.log_text()[-2000:]
    assert states[0] == 0
    assert len(states) == len(set(states)), f"{len(states) - len(set(states))} repeated joint_states stamps"
    assert len(clocks) == len(set(clocks)), f"{len(clocks) - len(set(clocks))} repeated /clock stamps"
    assert "re-sending state 0" not in sim.log_text()


def test_lockstep_timeout_brakes_then_releases(processes, ros_node):
    """No answer within lockstep_timeout: that period is braked (q held, qdot 0, effort 0)
    instead of applying the last torque again; answers again release the brakes."""
    push = np.zeros(6)
    push[1] = 30.0                                   # the last torque would keep accelerating joint2
    talking = {"on": True}
    ctl = Controller(ros_node, lambda m: gravity_answer(push)(m) if talking["on"] else None)
    sim = start_sim(processes, "mode:=lockstep", "lockstep_timeout:=0.05")
    ctl.wait_until(100 * MS)
    assert ctl.states[ctl.latest()][1][1] != 0.0       # moving under the push
    talking["on"] = False
    t_stop = ctl.latest()
    assert ros_node.spin_until(lambda: ctl.latest() >= t_stop + 10 * MS, 30.0), "no advance without answers"
    braked = [ctl.states[t] for t in sorted(ctl.states) if t >= t_stop + 2 * MS]
    for q, qdot, effort in braked:
        np.testing.assert_array_equal(q, braked[0][0])
        assert not qdot.any() and not effort.any()
    assert "brakes engaged for the period" in sim.log_text()
    talking["on"] = True
    t_resume = ctl.latest()
    ctl.wait_until(t_resume + 50 * MS)
    assert ctl.states[ctl.latest()][1].any(), "still braked after the answers resumed"
    assert "brakes released" in sim.log_text()
    line = diagnostics(sim, processes)
    assert re.search(r"brake engagements [1-9]", line), line


def test_the_commander_parameter_names_the_one_writer_applied(processes, ros_node):
    """commander:=responder_b: time 0 waits for that node's writer; the other responder (which
    started first, 30 N m more on joint 2) is refused from the first state on, counted per writer
    as many times as it published; every state's torque is responder_b's (G(q))."""
    from cea_arm_ros.testing import WriterCounts

    writers = WriterCounts(ros_node, JointState, "effort_commands", qos.EFFORT_COMMANDS)
    watcher = Controller(ros_node)
    sim = start_sim(processes, "mode:=lockstep", "commander:=responder_b")
    responder = [sys.executable, "-m", "cea_arm_control.gravity_responder", "--ros-args"]
    other = processes.start_command([*responder, "-r", "__node:=responder_a", "-p",
                                     "effort_offset:=[0.0, 30.0, 0.0, 0.0, 0.0, 0.0]"], name="responder_a")
    assert ros_node.spin_until(lambda: ros_node.node.count_publishers("effort_commands") >= 2, 30.0)
    ros_node.spin(0.5)
    assert watcher.latest() < 0, "time 0 went out before the named commander's writer was there"
    processes.start_command([*responder, "-r", "__node:=responder_b"], name="responder_b")
    watcher.wait_until(300 * MS, timeout=120.0)
    writers.poll()                               # names from the graph while both run
    processes.stop(other)
    line = diagnostics(sim, processes)
    writers.poll()
    published = writers.by_name(writers.published)
    assert f"refused from writers not commanding {{'/responder_a': {published['/responder_a']}}}" in line, \
        (line, published)
    assert "commander /responder_b (1 so far)" in line and "refused {}" in line, line
    for t in range(MS, 300 * MS + 1, MS):        # the torque applied over each period: G(q) of the state before
        q_before = watcher.states[t - MS][0]
        np.testing.assert_allclose(watcher.states[t][2], gravity_torque(PARAMS, q_before), atol=1e-9)
    assert "/responder_b commands the arm (named by the commander parameter)" in sim.log_text()


def test_run_parameters_say_what_the_run_is_simulated_with(processes, ros_node):
    """~/run_parameters (latched): the model file's digest, the payload, step, rate and initial state
    the node was started with, for a recorder that matches even after it was sent."""
    from std_msgs.msg import String

    from cea_arm_model.params import params_digest
    from cea_arm_ros.run_parameters import decode

    processes.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep", "-p", "payload_mass:=2.5",
                                           "-p", "payload_position:=[0.0, 0.0, 0.1]", "-p", "physics_step:=0.0005"])
    records = []
    ros_node.node.create_subscription(String, "/cea_arm_sim/run_parameters", lambda m: records.append(decode(m.data)),
                                      qos.RUN_PARAMETERS)
    assert ros_node.spin_until(lambda: records, 30.0), "no run_parameters"
    r = records[0]
    assert r["model_sha256"] == params_digest() and r["joint_names"] == list(load_params().joint_names)
    assert (r["mode"], r["payload_mass"], r["payload_position"]) == ("lockstep", 2.5, [0.0, 0.0, 0.1])
    assert (r["physics_step"], r["publish_rate"]) == (0.0005, 1000.0)
    assert r["torque_limits"] == load_params().torque_limit.tolist() and len(r["initial_positions"]) == 6


def test_pause_at_holds_the_run_until_it_is_set_later_and_realtime_refuses_it(processes, ros_node):
    """Lockstep with pause_at: the run holds at the first state at or after it (its answer kept, no
    lockstep timeout however long), a later pause_at runs it on to there, a negative one runs on;
    the held periods change nothing (the states equal a run never paused). Realtime refuses it."""
    from rclpy.parameter_client import AsyncParameterClient

    offset = np.array([5.0, -5.0, 3.0, 1.0, -1.0, 0.5])
    ctl = Controller(ros_node, gravity_answer(offset))
    sim = start_sim(processes, "mode:=lockstep", "pause_at:=0.1", "lockstep_timeout:=0.1")
    client = AsyncParameterClient(ros_node.node, "cea_arm_sim")
    ctl.wait_until(100 * MS)
    ros_node.spin(0.5)                       # five lockstep timeouts' worth of wall time held
    assert ctl.latest() == 100 * MS, f"ran past the pause to {ctl.latest()} ns"
    assert ros_node.spin_until(client.services_are_ready, 60.0)
    assert ros_node.set_parameter(client, "pause_at", 0.25).successful
    ctl.wait_until(250 * MS)
    ros_node.spin(0.3)
    assert ctl.latest() == 250 * MS
    assert ros_node.set_parameter(client, "pause_at", -1.0).successful
    ctl.wait_until(400 * MS)
    paused = ctl.positions(400 * MS)
    log = diagnostics(sim, processes)
    assert "lockstep timeouts 0" in log and "paused at t = 0.100 s" in sim.log_text() \
        and "resumed at t = 0.250 s" in sim.log_text(), sim.log_text()[-3000:]

    straight = Controller(ros_node, gravity_answer(offset))
    start_sim(processes, "mode:=lockstep")
    straight.wait_until(400 * MS)
    assert np.abs(paused[-1] - Q_DI).max() > 1e-4          # the arm moved
    np.testing.assert_array_equal(paused, straight.positions(400 * MS))

    rt = start_sim(processes, "mode:=realtime", "pause_at:=1.0")
    assert rt.popen.wait(timeout=60) == 1
    assert "pause_at: lockstep only" in rt.log_text(), rt.log_text()
