"""Tolerance violations of ``~/follow_joint_trajectory`` goals, driven from another process: the
simulated arm carries a payload the controller's model does not know (the simulator's
``payload_mass``), so PD + gravity settles off its set-point by e = Kp^-1 (G_payload(q) -
G(q)) (at rest: Kp e + G(q) = G_payload(q)), and tolerances tighter than that are violated.

Expected values: the error a result reports is the tracking_error the controller published
for the stamp it names; after an abort the set-point is the q measured at that update (held);
the settled error is Kp^-1 (G_payload - G) of the measured q (the model, cea_arm_model).
"""

from __future__ import annotations

import os
import re
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from action_client import ABORTED, SUCCEEDED, assert_held, quintic_goal, start  # noqa: E402

from cea_arm_model import gravity_torque, load_params  # noqa: E402
from cea_arm_model.payload import with_payload  # noqa: E402
from cea_arm_report.scenario import load_report_scenario  # noqa: E402

ARM = load_params()
REPORT = load_report_scenario()
PAYLOAD = 5.0  # [kg] at the tool frame's origin
VIOLATION = re.compile(r"on (joint\d): position error .*? ([-+][\d.e-]+) rad, tolerance ([\d.e-]+) rad, "
                       r"at t = ([\d.]+) s \(trajectory end ([\d.]+) s\)")


@pytest.fixture(scope="module")
def loaded_arm(tmp_path_factory):
    with start(tmp_path_factory.mktemp("follow_joint_trajectory_payload") / "logs",
               sim_args=["-p", f"payload_mass:={PAYLOAD}"]) as (probe, procs):
        yield probe


def static_offset(q) -> np.ndarray:
    """e = Kp^-1 (G_payload(q) - G(q)) [rad]: the settled q_d - q of PD + gravity with the payload."""
    from cea_arm_model.gains import designed_gains

    kp, _ = designed_gains()
    return (gravity_torque(with_payload(ARM, PAYLOAD), q) - gravity_torque(ARM, q)) / kp


def reported(arm, result):
    """(joint index, value [rad], tolerance, t [ns], end [ns]) the error_string states; the value
    is the published tracking_error of that stamp."""
    m = VIOLATION.search(result.error_string)
    assert m, result.error_string
    j = int(m.group(1)[-1]) - 1
    t_ns = round(float(m.group(4)) * 1000) * 1_000_000
    value, tol = float(m.group(2)), float(m.group(3))
    assert arm.spin_until(lambda: t_ns in arm.errors, 10.0), f"no tracking_error stamped {t_ns} ns"
    assert value == pytest.approx(arm.errors[t_ns][0][j], rel=1e-5), (value, arm.errors[t_ns][0])
    assert abs(value) > tol
    return j, value, tol, t_ns, round(float(m.group(5)) * 1e9)


@pytest.mark.slow
def test_path_tolerance_violated_by_an_unmodelled_payload(loaded_arm):
    """The report's quintic with a path tolerance of half the payload's static offset: aborted
    PATH_TOLERANCE_VIOLATED before the end, naming the joint and the error, and the arm holds."""
    arm = loaded_arm
    offset = np.abs(static_offset(REPORT.q_df)).max()
    status, result, feedback = arm.run(quintic_goal(arm, REPORT.q_df, 1.0, path=0.5 * offset))
    assert (status, result.error_code) == (ABORTED, arm.FJT.Result.PATH_TOLERANCE_VIOLATED), result
    j, value, tol, t_ns, end_ns = reported(arm, result)
    assert t_ns < end_ns and tol == pytest.approx(0.5 * offset, rel=1e-5)
    assert assert_held(arm, t_ns - 1, "after the path violation") == t_ns + 1_000_000


@pytest.mark.slow
def test_goal_tolerance_violated_by_an_unmodelled_payload(loaded_arm):
    """Path tolerance erased (-1), goal tolerance half the static offset, goal_time_tolerance
    0.2 s: aborted GOAL_TOLERANCE_VIOLATED 0.2 s after the end (the first update past it); the
    arm holds, and the error it settles to is the model's Kp^-1 (G_payload - G)."""
    arm = loaded_arm
    offset = np.abs(static_offset(REPORT.q_di)).max()
    status, result, _ = arm.run(quintic_goal(arm, REPORT.q_di, 0.5, path=-1.0, goal_tol=0.5 * offset, goal_time=0.2))
    assert (status, result.error_code) == (ABORTED, arm.FJT.Result.GOAL_TOLERANCE_VIOLATED), result
    j, value, tol, t_ns, end_ns = reported(arm, result)
    assert 200_000_000 < t_ns - end_ns <= 202_000_000, (t_ns, end_ns)
    assert assert_held(arm, t_ns - 1, "after the goal violation") == t_ns + 1_000_000
    arm.spin_until(lambda: max(arm.errors) > t_ns + 1_500_000_000, 60.0)
    t_last = max(t for t in arm.errors if t in arm.states)
    np.testing.assert_allclose(arm.errors[t_last][0], static_offset(arm.states[t_last][0]), rtol=0, atol=1e-5)


@pytest.mark.slow
def test_default_tolerances_come_from_the_constraints_parameters(loaded_arm):
    """constraints.<joint>.trajectory set at run time is the path tolerance of a goal that gives
    none (aborted, the tolerance reported is the parameter's), and a goal's -1 erases it
    (the same motion succeeds)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    arm = loaded_arm
    tol = 0.5 * np.abs(static_offset(REPORT.q_df)).max()
    client = arm.tn.node.create_client(SetParameters, "/cea_arm_controller/set_parameters")
    assert client.wait_for_service(timeout_sec=20.0)

    def set_all(value):
        request = SetParameters.Request(parameters=[Parameter(f"constraints.joint{k}.trajectory", value=value)
                                                    .to_parameter_msg() for k in range(1, 7)])
        future = client.call_async(request)
        assert arm.spin_until(future.done, 20.0)
        assert all(r.successful for r in future.result().results), future.result()

    set_all(tol)
    try:
        status, result, _ = arm.run(quintic_goal(arm, REPORT.q_di, 1.0))
        assert (status, result.error_code) == (ABORTED, arm.FJT.Result.PATH_TOLERANCE_VIOLATED), result
        assert reported(arm, result)[2] == pytest.approx(tol, rel=1e-5)
        status, result, _ = arm.run(quintic_goal(arm, REPORT.q_df, 1.0, path=-1.0))
        assert status == SUCCEEDED, result
    finally:
        set_all(0.0)
