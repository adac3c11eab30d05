"""The run checks shared by ``bag check`` and the demo, on synthetic arrays (no bag, no ROS).

Numbers are identities: a stream at exactly 1 ms with 3 messages dropped has one 4 ms step.
"""

import numpy as np

from cea_arm_bag.run_check import check_applied_torques, check_gaps, check_tracking

NAMES = [f"joint{j}" for j in range(1, 7)]


def test_gaps_measure_the_largest_step_and_count_the_missing():
    t = np.arange(100) * 1e-3
    ok = check_gaps(t, 1e-3, "no gaps in s")
    assert ok.passed and ok.value == np.max(np.diff(t)) and ok.threshold == 1.5e-3
    holed = np.delete(t, [40, 41, 42])
    bad = check_gaps(holed, 1e-3, "no gaps in s")
    assert not bad.passed and abs(bad.value - 4e-3) < 1e-12
    assert "1 gaps (~3 missing)" in bad.detail and bad.line().startswith("FAIL  no gaps in s: ")
    assert not check_gaps(t[:1], 1e-3, "x").passed


def test_repeated_stamps_fail_unless_allowed():
    t = np.arange(50) * 1e-3
    t = np.insert(t, 10, t[9])  # stamp 9 ms twice (a re-sent message)
    assert not check_gaps(t, 1e-3, "x").passed
    assert "1 non-increasing stamps" in check_gaps(t, 1e-3, "x").detail
    assert check_gaps(t, 1e-3, "x", allow_repeats=True).passed
    assert not check_gaps(t[::-1], 1e-3, "x", allow_repeats=True).passed  # decreasing


def test_torque_at_the_limit_passes_unless_saturation_fails():
    limit = np.arange(1.0, 7.0) * 10
    effort = np.zeros((5, 6))
    effort[2] = -limit  # every joint reaches its limit once
    assert all(c.passed for c in check_applied_torques(effort, NAMES, limit))
    strict = check_applied_torques(effort, NAMES, limit, name="{joint} peak torque", saturation_fails=True)
    assert [c.name for c in strict] == [f"{n} peak torque" for n in NAMES]
    assert not any(c.passed for c in strict)
    effort[2] *= 0.999
    assert all(c.passed for c in check_applied_torques(effort, NAMES, limit, saturation_fails=True))


def test_tracking_checks_each_joint_and_refuses_an_empty_stream():
    error = np.zeros((10, 6))
    error[3, 2] = -0.06
    checks = check_tracking(error, NAMES, 0.05)
    assert [c.passed for c in checks] == [True, True, False, True, True, True]
    assert checks[2].name == "max tracking error joint3" and checks[2].value == 0.06
    empty = check_tracking(np.zeros((0, 6)), NAMES, 0.05)
    assert len(empty) == 1 and not empty[0].passed and "no tracking_error messages" in empty[0].detail
