"""Trajectory validation and sampling: interpolation identities, JTC semantics, refusals."""

import numpy as np
import pytest

from cea_arm_control.trajectory_sampler import (
    DesiredState,
    TrajectoryError,
    TrajectorySampler,
    check_late_start,
    late_start_jump,
    validate_trajectory,
)
from cea_arm_model import load_params, quintic
from cea_arm_model.polynomial import evaluate_polynomial
from cea_arm_report.scenario import load_report_scenario

ARM = load_params()
NAMES = list(ARM.joint_names)
NS = 1_000_000_000


def _points(positions, velocities=None, accelerations=None):
    out = []
    for i, p in enumerate(positions):
        out.append({
            "positions": list(p),
            "velocities": [] if velocities is None else list(velocities[i]),
            "accelerations": [] if accelerations is None else list(accelerations[i]),
        })
    return out


def _validate(points, times, names=NAMES):
    return validate_trajectory(names, points, times, NAMES, ARM.q_min, ARM.q_max)


def test_report_quintic_as_two_points_equals_the_models_quintic():
    """A rest-to-rest two-point trajectory with zero v, a is the report's r(s) = 10s^3-15s^4+6s^5."""
    sc = load_report_scenario()
    zeros = np.zeros((2, 6))
    traj = _validate(_points([sc.q_di, sc.q_df], zeros, zeros), [0.0, sc.t_f])
    assert traj.interpolation == "quintic"
    start = 5 * NS
    sampler = TrajectorySampler(traj, start, start, DesiredState.hold(sc.q_di))
    ts = np.linspace(0.0, sc.t_f, 51)
    ref_q, ref_qd, ref_qdd = quintic(sc.q_di, sc.q_df, sc.t_f, ts)
    for k, t in enumerate(ts):
        s = sampler.sample(start + int(round(t * 1e9)))
        np.testing.assert_allclose(s.q, ref_q[k], atol=1e-9)
        np.testing.assert_allclose(s.qdot, ref_qd[k], atol=1e-7)
        np.testing.assert_allclose(s.qddot, ref_qdd[k], atol=1e-5)


def test_multi_point_sampling_passes_through_points_and_is_continuous():
    rng = np.random.default_rng(0)
    mid = (ARM.q_min + ARM.q_max) / 2
    pos = mid + rng.uniform(-0.3, 0.3, (4, 6))
    vel = rng.uniform(-0.5, 0.5, (4, 6))
    acc = rng.uniform(-1, 1, (4, 6))
    times = [0.2, 0.5, 0.9, 1.4]
    for v, a, kind in ((vel, acc, "quintic"), (vel, None, "cubic"), (None, None, "linear")):
        traj = _validate(_points(pos, v, a), times)
        assert traj.interpolation == kind
        start = 1000 * NS
        now_state = DesiredState.hold(mid)
        sampler = TrajectorySampler(traj, start, start, now_state)
        # Starts from the desired state at activation (first point is later: lead-in segment).
        np.testing.assert_allclose(sampler.sample(start).q, mid, atol=1e-12)
        for i, t in enumerate(times):
            ns = start + int(round(t * 1e9))
            s = sampler.sample(ns)
            np.testing.assert_allclose(s.q if i < 3 else s.q, pos[i], atol=1e-9)
            if v is not None and i < 3:
                np.testing.assert_allclose(s.qdot, v[i], atol=1e-7)
            # continuity across the point: just before equals at
            before = sampler.sample(ns - 1)
            np.testing.assert_allclose(before.q, pos[i], atol=1e-6)
        # After the end: hold the last position, standing still.
        after = sampler.sample(start + 10 * NS)
        np.testing.assert_allclose(after.q, pos[-1])
        np.testing.assert_allclose(after.qdot, 0.0)
        assert sampler.finished(start + int(1.4e9))


def test_lead_in_starts_from_a_moving_desired_state():
    rng = np.random.default_rng(0)
    mid = (ARM.q_min + ARM.q_max) / 2
    moving = DesiredState(mid, rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6))
    goal = mid + 0.2
    traj = _validate(_points([goal], np.zeros((1, 6)), np.zeros((1, 6))), [0.3])
    sampler = TrajectorySampler(traj, 0, 0, moving)
    s = sampler.sample(0)
    np.testing.assert_allclose(s.q, moving.q, atol=1e-12)
    np.testing.assert_allclose(s.qdot, moving.qdot, atol=1e-12)
    np.testing.assert_allclose(s.qddot, moving.qddot, atol=1e-12)
    np.testing.assert_allclose(sampler.sample(int(0.3e9) - 1).q, goal, atol=1e-6)


def test_first_point_at_zero_is_used_directly():
    mid = (ARM.q_min + ARM.q_max) / 2
    traj = _validate(_points([mid + 0.1, mid + 0.2]), [0.0, 1.0])
    sampler = TrajectorySampler(traj, 0, 0, DesiredState.hold(mid))
    np.testing.assert_allclose(sampler.sample(0).q, mid + 0.1, atol=1e-12)


def test_activation_after_the_stamp_skips_into_the_trajectory():
    """A start stamp in the past: sampling continues where the trajectory is now."""
    mid = (ARM.q_min + ARM.q_max) / 2
    traj = _validate(_points([mid, mid + 0.2]), [0.0, 1.0])
    sampler = TrajectorySampler(traj, 0, int(0.5e9), DesiredState.hold(mid - 0.3))
    np.testing.assert_allclose(sampler.sample(int(0.5e9)).q, mid + 0.1, atol=1e-12)


def test_late_start_jump_is_the_motion_skipped():
    """Taking over late: past the first point the jump is the trajectory's own sample minus the
    current set-point (linear identity); before it, the part of the on-time lead-in skipped,
    none when the lead-in continues the motion it replaces; none when on time.
    ``check_late_start`` refuses past the tolerance, naming the joint."""
    mid = (ARM.q_min + ARM.q_max) / 2
    d = np.array([0.0, 0.2, 0.0, 0.0, 0.0, -0.1])
    traj = _validate(_points([mid, mid + d]), [0.5, 1.5])
    here = DesiredState.hold(mid)
    start = 2 * NS
    np.testing.assert_array_equal(late_start_jump(traj, start, start, here, here), 0.0)
    np.testing.assert_array_equal(late_start_jump(traj, start, start - 1, here, here), 0.0)
    np.testing.assert_allclose(late_start_jump(traj, start, start + int(1.0e9), here, here), 0.5 * d, atol=1e-12)
    # Before the first point: the lead-in from mid - d (at the start) to mid, 0.2 s of its 0.5 s
    # skipped: a held arm is 0.4 d behind; one ramping from mid - d at d / 0.5 s is where it runs.
    away = DesiredState.hold(mid - d)
    np.testing.assert_allclose(late_start_jump(traj, start, start + int(0.2e9), away, away), 0.4 * d, atol=1e-12)
    ramp = DesiredState.hold(mid - d + 0.4 * d)
    np.testing.assert_allclose(late_start_jump(traj, start, start + int(0.2e9), away, ramp), 0.0, atol=1e-12)
    check_late_start(traj, start, start + int(1.0e9), here, here, 0.11, NAMES)
    with pytest.raises(TrajectoryError, match=r"it took over 1000.0 ms after its start \(stamp 2.000000 s, "
                       r"controller's time 3.000000 s\), where its set-point is \+0.1000 rad from the current one "
                       r"on joint2 \(more than late_start_tolerance 0.09 rad\)"):
        check_late_start(traj, start, start + int(1.0e9), here, here, 0.09, NAMES)


def test_joint_names_in_any_order_are_reordered():
    rng = np.random.default_rng(0)
    mid = (ARM.q_min + ARM.q_max) / 2
    q = mid + rng.uniform(-0.2, 0.2, 6)
    perm = rng.permutation(6)
    traj = _validate(_points([q[perm]]), [1.0], names=[NAMES[j] for j in perm])
    np.testing.assert_allclose(traj.positions[0], q)


def _good():
    mid = (ARM.q_min + ARM.q_max) / 2
    return _points([mid, mid + 0.1], np.zeros((2, 6))), [0.5, 1.0]


@pytest.mark.parametrize("mutate, match", [
    (lambda n, p, t: (n[:5] + ["wrist"], p, t), r"unknown joint names \['wrist'\]"),
    (lambda n, p, t: (n[:5], [dict(x, positions=x["positions"][:5], velocities=x["velocities"][:5]) for x in p], t),
     r"missing joints \['joint6'\]"),
    (lambda n, p, t: (n[:5] + ["joint1"], p, t), r"repeated joint names \['joint1'\]"),
    (lambda n, p, t: (n, p, [1.0, 1.0]), "not strictly increasing"),
    (lambda n, p, t: (n, p, [1.0, 0.5]), "not strictly increasing"),
    (lambda n, p, t: (n, p, [-0.5, 1.0]), "negative"),
    (lambda n, p, t: (n, [dict(p[0], positions=[float("nan")] + p[0]["positions"][1:]), p[1]], t),
     "positions of point 0 holds NaN"),
    (lambda n, p, t: (n, [p[0], dict(p[1], velocities=[float("inf")] * 6)], t), "velocities of point 1 holds NaN"),
    (lambda n, p, t: (n, [p[0], dict(p[1], positions=[ARM.q_max[0] + 0.1] + p[1]["positions"][1:])], t),
     "joint1 at point 1 .* outside its limits"),
    (lambda n, p, t: (n, [p[0], dict(p[1], positions=p[1]["positions"][:4])], t), "inconsistent lengths"),
    (lambda n, p, t: (n, [p[0], dict(p[1], velocities=[])], t), "inconsistent lengths"),
    (lambda n, p, t: (n, [dict(x, accelerations=[0.0] * 6, velocities=[]) for x in p], t),
     "accelerations given without velocities"),
    (lambda n, p, t: (n, p, [0.5]), "inconsistent lengths: 1 times for 2 points"),
    (lambda n, p, t: (n, [], []), "no points"),
])
def test_bad_trajectories_are_refused_with_a_reason(mutate, match):
    points, times = _good()
    names, points, times = mutate(list(NAMES), points, times)
    with pytest.raises(TrajectoryError, match=match):
        _validate(points, times, names=names)


def test_good_trajectory_passes():
    points, times = _good()
    traj = _validate(points, times)
    assert traj.interpolation == "cubic" and traj.duration == pytest.approx(1.0)


def test_segments_built_from_two_points_equal_the_coefficient_functions():
    """The sampler's segment (endpoint form, built from the stacked point values when time
    reaches it) is the segment of ``segment_coefficients`` (the coefficient functions)."""
    from cea_arm_control.trajectory_sampler import segment_coefficients

    rng = np.random.default_rng(3)
    mid = (ARM.q_min + ARM.q_max) / 2
    m = 40
    pos = mid + rng.uniform(-0.3, 0.3, (m, 6))
    vel, acc = rng.uniform(-0.5, 0.5, (m, 6)), rng.uniform(-1, 1, (m, 6))
    times = np.cumsum(rng.uniform(0.001, 0.1, m))
    for v, a in ((vel, acc), (vel, None), (None, None)):
        traj = _validate(_points(pos, v, a), times)
        fields = [f for f in (pos, v, a) if f is not None]
        np.testing.assert_array_equal(traj.point_values, np.stack(fields, axis=1))
        sampler = TrajectorySampler(traj, 0, 0, DesiredState.hold(pos[0]))
        for i in range(1, m):
            t_ns = int(round((times[i - 1] + 0.4 * (times[i] - times[i - 1])) * 1e9))
            coeffs, t_segment = sampler.segment_at(t_ns)
            expected = segment_coefficients(None, traj, i, times[i] - times[i - 1])
            for got, want in zip(evaluate_polynomial(coeffs, t_segment), evaluate_polynomial(expected, t_segment)):
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
            assert sampler.segment_at(t_ns)[0] is coeffs  # built once per segment


@pytest.mark.parametrize("mutate, match", [
    (lambda n, t, p, v, a: (n[:5] + ["wrist"], t, p, v, a), r"unknown joint names \['wrist'\]"),
    (lambda n, t, p, v, a: (n, t, p[:, :5], v, a), "inconsistent lengths: point 0 has 5 positions for 6"),
    (lambda n, t, p, v, a: (n, [1.0, 1.0], p, v, a), "not strictly increasing"),
    (lambda n, t, p, v, a: (n, [-0.5, 1.0], p, v, a), "negative"),
    (lambda n, t, p, v, a: (n, t, np.where(np.arange(6) == 2, np.nan, p), v, a), "positions of point 0 holds NaN"),
    (lambda n, t, p, v, a: (n, t, p, v, np.zeros((2, 6))), "accelerations given without velocities"),
    (lambda n, t, p, v, a: (n, t, p + np.array([[0, 0, 0, 0, 0, 0], [10.0, 0, 0, 0, 0, 0]]), v, a),
     "joint1 at point 1 .* outside its limits"),
    (lambda n, t, p, v, a: (n, [], p[:0], v, a), "no points"),
    (lambda n, t, p, v, a: (n, t, None, v, a), "points have no positions"),
])
def test_arrays_are_refused_as_points_are(mutate, match):
    from cea_arm_control.trajectory_sampler import validate_arrays

    mid = (ARM.q_min + ARM.q_max) / 2
    names, times, pos = list(NAMES), [0.5, 1.0], np.array([mid, mid + 0.1])
    names, times, pos, vel, acc = mutate(names, times, pos, None, None)
    with pytest.raises(TrajectoryError, match=match):
        validate_arrays(names, times, pos, vel, acc, NAMES, ARM.q_min, ARM.q_max)


def test_arrays_and_points_give_the_same_trajectory():
    from cea_arm_control.trajectory_sampler import validate_arrays

    rng = np.random.default_rng(4)
    mid = (ARM.q_min + ARM.q_max) / 2
    perm = rng.permutation(6)
    pos, vel, acc = mid + rng.uniform(-0.2, 0.2, (5, 6)), rng.normal(size=(5, 6)), rng.normal(size=(5, 6))
    times = [0.1, 0.2, 0.4, 0.5, 0.9]
    names = [NAMES[j] for j in perm]
    given = [x[:, perm] for x in (pos, vel, acc)]  # in the message's name order
    a = validate_arrays(names, times, *given, NAMES, ARM.q_min, ARM.q_max)
    b = _validate(_points(*given), times, names=names)
    np.testing.assert_array_equal(a.positions, pos)
    for field in ("times", "positions", "velocities", "accelerations", "point_values"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
