"""Quintic joint moves: minimum time from the report's bound, stretched by inverse dynamics."""

import functools

import numpy as np
import pytest

from cea_arm_model import (
    check_torques,
    design_pd_gains,
    friction_torque,
    gravity_torque,
    inverse_dynamics,
    load_params,
    minimum_time,
    quintic,
)
from cea_arm_planner.joint_plan import (
    TORQUE_CHECK_SAMPLES,
    plan_joint_move,
    sample_times,
    torque_minimum_time,
    torque_profile,
    tracking_minimum_time,
)
from cea_arm_report.tracking import simulate_tracking

PARAMS = load_params()
# doc/robot.md / doc/reference.md, Q14 and Q18: mu2, the quintic's end points, its minimum time.
MU2 = 10.1986
Q_DI = np.array([-1.0, 0, -1, -1, -1, -1])
Q_DF = np.array([0.0, 1, 0, 0, 0, 0])
REPORT_T_MIN = 0.4102
# doc/robot.md q_i: the demo's minimum-time move q_df -> q_i; the report's tracking criterion.
Q_I = np.array([-np.pi / 2, 0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
TOLERANCE = 0.05
CONTROL_PERIOD = 1e-3


@functools.lru_cache(maxsize=1)
def _gains():
    """The controller's default gains (design_pd_gains at 1 ms), designed once per run."""
    return design_pd_gains(PARAMS, CONTROL_PERIOD)


def _dynamic_torque(q0, q1, duration):
    """tau - G (M, 6) [N m] of the quintic on the check grid, straight from the model."""
    t = np.linspace(0.0, duration, TORQUE_CHECK_SAMPLES)
    q, qd, qdd = quintic(q0, q1, duration, t)
    return inverse_dynamics(PARAMS, q, qd, qdd) + friction_torque(PARAMS, qd) - gravity_torque(PARAMS, q)


def _checked(q0, q1, duration):
    """check_torques on the planner's check grid, computed from the quintic at ``duration``."""
    t = np.linspace(0.0, duration, TORQUE_CHECK_SAMPLES)
    return check_torques(PARAMS, *quintic(q0, q1, duration, t))


@pytest.mark.parametrize("duration", [0.3, 0.5, 2.0])
def test_torque_profile_matches_inverse_dynamics_at_any_duration(duration):
    profile = torque_profile(PARAMS, Q_DI, Q_DF)
    np.testing.assert_allclose(profile.check(PARAMS, duration).peak, _checked(Q_DI, Q_DF, duration).peak,
                               rtol=1e-12, atol=1e-9)


def test_torque_minimum_time_puts_the_binding_joint_exactly_on_its_limit():
    fraction = 0.9
    t_star = torque_minimum_time(PARAMS, torque_profile(PARAMS, Q_DI, Q_DF), fraction)
    ratio = _checked(Q_DI, Q_DF, t_star).ratio
    assert np.max(ratio) == pytest.approx(fraction, rel=1e-9)
    assert np.max(_checked(Q_DI, Q_DF, 0.99 * t_star).ratio) > fraction
    assert np.all(_checked(Q_DI, Q_DF, 1.5 * t_star).ratio < fraction)


def test_minimum_time_starts_at_the_report_bound_and_is_stretched_only_when_torques_need_it():
    assert minimum_time(PARAMS, Q_DI, Q_DF, MU2) == pytest.approx(REPORT_T_MIN, abs=5e-5)
    for fraction in (1.0, 0.9, 0.5):
        plan = plan_joint_move(PARAMS, Q_DI, Q_DF, duration=0.0, mu2=MU2, sample_period=0.01, torque_fraction=fraction)
        needs_more = np.max(_checked(Q_DI, Q_DF, plan.report_bound).ratio) > fraction
        assert plan.stretched == needs_more
        assert plan.duration >= plan.report_bound
        assert np.max(plan.torque.ratio) <= fraction * (1 + 1e-9)
        if plan.stretched:
            assert plan.duration == pytest.approx(plan.torque_bound)
            assert "stretched from the report's bound" in plan.note
        else:
            assert plan.duration == pytest.approx(plan.report_bound)


def test_plan_ends_at_the_goal_at_rest_with_uniform_samples():
    plan = plan_joint_move(PARAMS, Q_DI, Q_DF, duration=0.0, mu2=MU2, sample_period=0.01)
    np.testing.assert_allclose(plan.q[0], Q_DI, atol=1e-12)
    np.testing.assert_allclose(plan.q[-1], Q_DF, atol=1e-12)
    for end in (0, -1):
        np.testing.assert_allclose(plan.qdot[end], 0.0, atol=1e-12)
        np.testing.assert_allclose(plan.qddot[end], 0.0, atol=1e-9)
    steps = np.diff(plan.t)
    assert plan.t[-1] == pytest.approx(plan.duration)
    assert np.all(steps <= 0.01 + 1e-12) and np.ptp(steps) < 1e-12


def test_feasible_requested_duration_is_kept_and_too_short_one_stretched():
    long = plan_joint_move(PARAMS, Q_DI, Q_DF, duration=1.0, mu2=MU2, sample_period=0.01)
    assert long.duration == 1.0 and not long.stretched
    short = plan_joint_move(PARAMS, Q_DI, Q_DF, duration=0.1, mu2=MU2, sample_period=0.01)
    assert short.stretched and short.duration == pytest.approx(short.torque_bound)
    assert "stretched from the requested 0.1000 s" in short.note
    # The report's bound is only a starting point: a shorter feasible request is honoured.
    # A wrist joint has far less inertia than mu2: moving joint 6 alone is faster than the bound.
    wrist = plan_joint_move(PARAMS, Q_DI, Q_DI + [0, 0, 0, 0, 0, 1.0], duration=0.15, mu2=MU2, sample_period=0.01)
    assert wrist.duration == 0.15 < wrist.report_bound and not wrist.stretched


def test_a_move_to_where_the_arm_is_holds_it():
    plan = plan_joint_move(PARAMS, Q_DI, Q_DI, duration=0.0, mu2=MU2, sample_period=0.01)
    assert plan.duration == 0.01 and len(plan.t) == 2
    np.testing.assert_array_equal(plan.q, np.vstack([Q_DI, Q_DI]))


def test_no_duration_fits_when_gravity_alone_exceeds_the_allowed_torque():
    with pytest.raises(ValueError, match="against gravity"):
        plan_joint_move(PARAMS, Q_DI, Q_DF, duration=0.0, mu2=MU2, sample_period=0.01, torque_fraction=0.01)


def test_sample_times_cover_the_duration_in_equal_steps():
    t = sample_times(0.4418, 0.01)
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.4418) and len(t) == 46


def test_a_goal_on_the_limits_is_reached_exactly_and_never_passed():
    # doc/robot.md q_f: joints 4 and 5 at +pi/2, their upper limits.
    q_f = np.array([0, np.pi / 4, 0, np.pi / 2, np.pi / 2, 0])
    start = np.array([-0.17, 1.05, -0.97, -0.81, 0.18, -1.04])
    plan = plan_joint_move(PARAMS, start, q_f, duration=0.0, mu2=MU2, sample_period=0.01)
    np.testing.assert_array_equal(plan.q[-1], q_f)
    assert np.all(plan.q <= PARAMS.q_max) and np.all(plan.q >= PARAMS.q_min)


@pytest.mark.parametrize("q0, q1", [(Q_DF, Q_I), (Q_DI, Q_DF)])
def test_tracking_bound_puts_the_binding_joint_exactly_on_kp_times_the_tolerance(q0, q1):
    kp = _gains().kp
    t_star = tracking_minimum_time(torque_profile(PARAMS, q0, q1), kp, TOLERANCE)
    ratio = np.max(np.abs(_dynamic_torque(q0, q1, t_star)), axis=0) / (kp * TOLERANCE)
    assert np.max(ratio) == pytest.approx(1.0, rel=1e-9)
    assert np.max(np.max(np.abs(_dynamic_torque(q0, q1, 0.99 * t_star)), axis=0) / (kp * TOLERANCE)) > 1.0
    # Halving the tolerance needs more time; the dynamic torque scales like 1/T^2 and 1/T.
    assert tracking_minimum_time(torque_profile(PARAMS, q0, q1), kp, TOLERANCE / 2) > t_star


def test_minimum_time_is_the_longest_of_report_torque_and_tracking_bounds():
    kp = _gains().kp
    plan = plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01,
                           tracking_kp=kp, tracking_tolerance=TOLERANCE)
    assert plan.duration == max(plan.report_bound, plan.torque_bound, plan.tracking_bound)
    assert plan.tracking_bound > max(plan.report_bound, plan.torque_bound)
    assert plan.bound == "tracking" and plan.stretched
    assert f"tracking error within {TOLERANCE:g} rad" in plan.note
    ratio = np.max(np.abs(_dynamic_torque(Q_DF, Q_I, plan.duration)), axis=0) / (kp * TOLERANCE)
    assert np.max(ratio) == pytest.approx(1.0, rel=1e-9)


def test_tracking_tolerance_zero_disables_the_constraint():
    kp = _gains().kp
    profile = torque_profile(PARAMS, Q_DF, Q_I)
    assert tracking_minimum_time(profile, kp, 0.0) == 0.0
    off = plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01,
                          tracking_kp=kp, tracking_tolerance=0.0)
    plain = plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01)
    assert off.tracking_bound == 0.0 and off.bound in ("report", "torque")
    assert off.duration == plain.duration == max(plain.report_bound, plain.torque_bound)
    with pytest.raises(ValueError, match="tracking_tolerance"):
        tracking_minimum_time(profile, kp, -0.01)
    with pytest.raises(ValueError, match="kp"):
        tracking_minimum_time(profile, kp[:5], TOLERANCE)


def test_a_requested_duration_is_not_subject_to_the_tracking_bound():
    kp = _gains().kp
    minimum = plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01,
                              tracking_kp=kp, tracking_tolerance=TOLERANCE)
    asked = 0.5 * (minimum.torque_bound + minimum.tracking_bound)  # torque-feasible, not trackable
    plan = plan_joint_move(PARAMS, Q_DF, Q_I, duration=asked, mu2=MU2, sample_period=0.01,
                           tracking_kp=kp, tracking_tolerance=TOLERANCE)
    assert plan.duration == asked and plan.bound == "requested" and not plan.stretched
    assert f"at minimum time tracking within {TOLERANCE:g} rad needs" in plan.note


@pytest.mark.slow
def test_the_controller_tracks_the_minimum_time_move_within_the_tolerance():
    """Closed loop with the model: PD + gravity at the designed gains, 1 ms, RK4 physics."""
    gains = _gains()
    plan = plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01,
                           tracking_kp=gains.kp, tracking_tolerance=TOLERANCE)

    def worst_error(duration):
        run = simulate_tracking(PARAMS, functools.partial(quintic, Q_DF, Q_I, duration), gains.kp, gains.kd,
                                t_final=duration, control_period=CONTROL_PERIOD, q0=Q_DF, t_end=duration + 0.3)
        assert not run.diverged
        return float(np.max(run.max_abs_error))

    assert worst_error(plan.duration) < TOLERANCE
    # Without the constraint the same move at the report's / torque bound is not tracked within it.
    assert worst_error(max(plan.report_bound, plan.torque_bound)) > TOLERANCE


def test_under_computed_torque_the_tracking_bound_gives_way_to_the_torque_bound():
    """The demo's minimum-time move q_df -> q_i: stretched by the PD tracking bound under pd_gravity;
    under computed_torque the longest of the report's and the torque bound, shorter."""
    kp = _gains().kp
    pd = plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01,
                         tracking_kp=kp, tracking_tolerance=TOLERANCE)
    ct = plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01,
                         tracking_kp=kp, tracking_tolerance=TOLERANCE, law="computed_torque")
    assert pd.bound == "tracking" and pd.stretched
    assert ct.tracking_bound == 0.0 and ct.bound in ("report", "torque")
    assert ct.duration == max(ct.report_bound, ct.torque_bound) == max(pd.report_bound, pd.torque_bound)
    assert ct.duration < pd.duration
    assert "computed torque feeds the dynamics forward: no PD tracking bound" in ct.note
    with pytest.raises(ValueError, match="law: must be one of"):
        plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01, law="pid")


@pytest.mark.slow
def test_computed_torque_tracks_its_shorter_minimum_time_move():
    """Closed loop with the model: computed torque at its designed gains tracks the move the planner
    gives it (no tracking bound) within the tolerance and without reaching the torque limits."""
    gains = design_pd_gains(PARAMS, CONTROL_PERIOD, law="computed_torque")
    plan = plan_joint_move(PARAMS, Q_DF, Q_I, duration=0.0, mu2=MU2, sample_period=0.01,
                           tracking_kp=_gains().kp, tracking_tolerance=TOLERANCE, law="computed_torque")
    run = simulate_tracking(PARAMS, functools.partial(quintic, Q_DF, Q_I, plan.duration), gains.kp, gains.kd,
                            t_final=plan.duration, control_period=CONTROL_PERIOD, q0=Q_DF, t_end=plan.duration + 0.3,
                            law="computed_torque", hard_stops=True)
    assert run.within_error(TOLERANCE), run.summary()
    assert run.within_torque_limits(), run.summary()
