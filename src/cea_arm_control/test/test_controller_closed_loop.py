"""Closed loop over DDS: simulator (lockstep) + controller, separate processes.

The report's quintic (q_di to q_df, t_f = 0.5 s, from cea_arm_report's scenario)
is sent as a joint_trajectory sampled every 10 ms with positions, velocities and
accelerations (quintic interpolation between samples reproduces it exactly). Bounds:
0.05 rad (the report's criterion) and the joint torque limits tau_max * r_red.
"""

import numpy as np
import pytest

from cea_arm_control.gains_files import DESIGNED_GAINS_FILE, REPORT_GAINS_FILE, installed_config
from cea_arm_model import load_params, quintic
from cea_arm_report.scenario import load_report_scenario

ARM = load_params()
SC = load_report_scenario()
NAMES = list(ARM.joint_names)
NS = 1_000_000_000
ERROR_BOUND = 0.05  # [rad], the report's tracking criterion


def _start_loop(processes, probe, gains_file):
    processes.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep",
                                           "-p", f"initial_positions:={SC.q_di.tolist()}"])
    ctl = processes.start("cea_arm_control", "controller", [
        "--ros-args", "--params-file", str(installed_config(gains_file)), "-p", "use_sim_time:=true"])
    probe.wait_connected()
    assert probe.tn.spin_until(lambda: len(probe.errors) > 20, 60.0), "the loop did not start"
    # The probe reads the arm from joint_states too: wait until that stream reaches it.
    assert probe.tn.spin_until(lambda: len(probe.states) > 20, 60.0), "no joint_states reach the test probe"
    return ctl


def _report_quintic_trajectory():
    t = np.linspace(0.0, SC.t_f, 51)
    q, qd, qdd = quintic(SC.q_di, SC.q_df, SC.t_f, t)
    return t, q, qd, qdd


def _run_quintic(processes, probe, gains_file, label, settle=0.3):
    """Track the report's quintic in closed loop; prints the per-joint max |error| and peak
    |command| under ``label``. Returns (controller process, errors (N, 6), commands (M, 6),
    applied torques (K, 6), final q (6,), max |error| (6,), peak |command| (6,))."""
    ctl = _start_loop(processes, probe, gains_file)
    t, q, qd, qdd = _report_quintic_trajectory()
    sent_after = probe.latest_stamp()
    probe.send(probe.trajectory(NAMES, t, q, qd, qdd))
    assert probe.log_has(ctl, "accepted trajectory: 51 points over 0.5000 s, quintic", timeout=10)
    # The motion starts when the controller takes the trajectory, which may be well after the
    # newest stamp the probe had when sending it (its readers lag a loaded machine's lockstep):
    # at the first error that is not zero (the arm rests exactly at q_di before).
    def started():
        return next((s for s in sorted(probe.errors) if s > sent_after and np.any(probe.errors[s][0])), None)

    assert probe.tn.spin_until(lambda: started() is not None, 60.0), "the motion did not start"
    end = started() + int((SC.t_f + settle) * NS)
    assert probe.wait_for_sim_time(end, timeout=90.0), "simulated time did not advance far enough"
    probe.tn.spin(0.2)
    stamps = sorted(s for s in probe.errors if s > sent_after)
    err = np.array([probe.errors[s][0] for s in stamps])
    cmd = np.array([probe.commands[s] for s in sorted(probe.commands) if s > sent_after])
    applied = np.array([probe.states[s][2] for s in sorted(probe.states) if s > sent_after])
    final_q = probe.states[max(probe.states)][0]
    max_err = np.abs(err).max(axis=0)
    peak_cmd = np.abs(cmd).max(axis=0)
    print(f"{label} at 1 kHz: max |error| {np.round(max_err, 4)}, peak |command| {np.round(peak_cmd, 1)}")
    return ctl, err, cmd, applied, final_q, max_err, peak_cmd


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_designed_gains_track_the_report_quintic(processes, probe):
    ctl, err, cmd, applied, final_q, max_err, peak_cmd = _run_quintic(processes, probe, DESIGNED_GAINS_FILE,
                                                                      "designed gains")
    assert len(err) > 700
    assert np.all(max_err < ERROR_BOUND), f"max |q_d - q| per joint {max_err}"
    assert np.all(peak_cmd < ARM.torque_limit), f"peak command {peak_cmd} vs limits {ARM.torque_limit}"
    assert np.all(np.abs(applied).max(axis=0) < ARM.torque_limit)
    assert "torque saturated" not in ctl.log_text()
    np.testing.assert_allclose(final_q, SC.q_df, atol=ERROR_BOUND)  # it did move to q_df


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_controller_state_is_reference_feedback_error_and_output(processes, probe):
    """~/controller_state (control_msgs/JointTrajectoryControllerState), 50 Hz of simulated time by
    default: feedback is the state of its stamp, error is tracking_error's, reference = feedback +
    error, reference accelerations the quintic's, output the effort command of that stamp."""
    from control_msgs.msg import JointTrajectoryControllerState

    states = {}
    probe.tn.node.create_subscription(JointTrajectoryControllerState, "/cea_arm_controller/controller_state",
                                      lambda m: states.setdefault(m.header.stamp.sec * NS + m.header.stamp.nanosec, m),
                                      1000)
    _run_quintic(processes, probe, DESIGNED_GAINS_FILE, "designed gains (controller state)", settle=0.1)
    stamps = sorted(s for s in states if s in probe.states and s in probe.errors and s in probe.commands)
    assert len(stamps) >= 20, f"only {len(stamps)} controller states matched the probe's streams"
    period = np.diff(sorted(states)[1:])     # from the second: the first comes with the first state
    assert np.all(period == NS // 50), f"controller_state not every 20 ms of simulated time: {np.unique(period)}"
    assert all(s % (NS // 50) == 0 for s in sorted(states)[1:])
    t0 = min(s for s in probe.errors if probe.errors[s][0].any())   # the motion's first update
    for s in stamps:
        m = states[s]
        assert list(m.joint_names) == NAMES
        q, qd, _ = probe.states[s]
        e, ed = probe.errors[s]
        np.testing.assert_array_equal(m.feedback.positions, q)
        np.testing.assert_array_equal(m.feedback.velocities, qd)
        np.testing.assert_array_equal(m.error.positions, e)
        np.testing.assert_array_equal(m.error.velocities, ed)
        np.testing.assert_allclose(m.reference.positions, q + e, rtol=0, atol=1e-12)
        np.testing.assert_allclose(m.reference.velocities, qd + ed, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(m.output.effort, probe.commands[s])
    moving = [s for s in stamps if t0 <= s <= t0 + int(0.45 * NS)]
    assert moving, "no controller state during the motion"
    for s in moving:   # the reference is the report's quintic where the motion is
        tau = (s - t0) * 1e-9
        q_ref, qd_ref, qdd_ref = quintic(SC.q_di, SC.q_df, SC.t_f, np.array([tau]))
        np.testing.assert_allclose(states[s].reference.accelerations, qdd_ref[0], rtol=0, atol=2.0)


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_report_gains_fail_on_joint6_at_1khz(processes, probe):
    """The report's finding at 1 ms: joint 6 goes unstable (error over the bound, torque on its limit)."""
    ctl, _, cmd, _, _, max_err, _ = _run_quintic(processes, probe, REPORT_GAINS_FILE, "report gains")
    j6 = 5
    on_limit = np.isclose(np.abs(cmd[:, j6]), ARM.torque_limit[j6], rtol=0, atol=1e-9)
    assert max_err[j6] > ERROR_BOUND or on_limit.any(), "joint 6 did not fail with the report's gains"
    assert on_limit.sum() > 10, f"joint 6 command reached its {ARM.torque_limit[j6]} N m limit only {on_limit.sum()} times"
    saturation_lines = [ln for ln in ctl.log_text().splitlines() if "torque saturated on" in ln]
    assert any("'joint6'" in ln for ln in saturation_lines), "the controller did not log joint 6's saturation"


BAD_KINDS = [
    # (description, mutate(names, times, positions) -> (names, times, positions, velocities), log text)
    ("unknown joint", lambda n, t, p: (n[:5] + ["wrist"], t, p, None), "unknown joint names ['wrist']"),
    ("missing joint", lambda n, t, p: (n[:5], t, p[:, :5], None), "missing joints ['joint6']"),
    ("repeated joint", lambda n, t, p: (n[:5] + ["joint2"], t, p, None), "repeated joint names ['joint2']"),
    ("non-increasing times", lambda n, t, p: (n, [t[0], t[0]], p, None),
     "time_from_start not strictly increasing"),
    ("NaN", lambda n, t, p: (n, t, np.where(np.arange(6) == 2, np.nan, p), None), "positions of point 0 holds NaN"),
    ("outside limits", lambda n, t, p: (n, t, p + np.array([0, 0, 0, 0, 3.0, 0]), None),
     "position of joint5 at point 0"),
    ("inconsistent lengths", lambda n, t, p: (n, t, p, np.zeros((2, 4))), "inconsistent lengths"),
]


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_bad_trajectories_are_refused_and_tracking_continues(processes, probe):
    ctl = _start_loop(processes, probe, DESIGNED_GAINS_FILE)
    goal = SC.q_di + 0.2
    t0 = probe.latest_stamp()
    probe.send(probe.trajectory(NAMES, [1.0], [goal], [np.zeros(6)], [np.zeros(6)]))
    assert probe.log_has(ctl, "accepted trajectory", timeout=10)
    bad_positions = np.stack([SC.q_di + 0.1, SC.q_di + 0.15])
    for what, mutate, text in BAD_KINDS:
        names, times, pos, vel = mutate(list(NAMES), [0.5, 1.0], bad_positions)
        probe.send(probe.trajectory(names, times, pos, vel))
        assert probe.log_has(ctl, f"refused trajectory: {text}", timeout=10), f"{what} was not refused"
    assert ctl.log_text().count("refused trajectory") == len(BAD_KINDS)
    assert ctl.log_text().count("accepted trajectory") == 1
    assert probe.wait_for_sim_time(t0 + int(1.4 * NS), timeout=90.0)
    probe.tn.spin(0.2)
    err = np.array([probe.errors[s][0] for s in sorted(probe.errors) if s > t0])
    assert np.abs(err).max() < ERROR_BOUND
    np.testing.assert_allclose(probe.states[max(probe.states)][0], goal, atol=0.01)
    assert ctl.running
