"""Closed-loop tracking runs on the simulator's core (report Q20, doc/robot.md item 4; computed
torque; hard stops), and that they are the simulator's own runs.

Expected numbers come from doc/reference.md / doc/robot.md (Q20 rows), from identities (a
run is ArmSimulation fed the law's held torques), or from the criteria themselves.
"""

import functools

import numpy as np
import pytest

from cea_arm_model import CONTROL_PERIOD, TRACKING_TOLERANCE, design_pd_gains, inertia_matrix, quintic, stability_report
from cea_arm_model.control_design import law_torque
from cea_arm_model.simulation import ArmSimulation
from cea_arm_report.tracking import simulate_tracking

CONTROLLER_PERIOD = 1e-3


@pytest.fixture(scope="module")
def designed(params):
    return design_pd_gains(params, CONTROLLER_PERIOD)


@pytest.fixture(scope="module")
def ct_gains(params):
    return design_pd_gains(params, CONTROL_PERIOD, law="computed_torque")


@pytest.fixture(scope="module")
def reference(scenario):
    return functools.partial(quintic, scenario.q_di, scenario.q_df, scenario.t_f)


@pytest.fixture(scope="module")
def run_report(params, scenario, reference):
    """The report's gains at its 0.1 ms loop and at 1 ms, RK4 at 0.1 ms, to t_f."""
    def run(period):
        return simulate_tracking(params, reference, scenario.kp, scenario.kd, t_final=scenario.t_f,
                                 control_period=period, physics_step=scenario.control_loop_period)
    return {"0.1ms": run(scenario.control_loop_period), "1ms": run(CONTROLLER_PERIOD)}


def test_report_gains_at_0p1ms_reproduce_q20(run_report, params):
    run = run_report["0.1ms"]
    # doc/reference.md: max error 0.0361 rad (joint 4); peak torques ~ (233, 386, 87, 38, 38, 37) N m
    assert run.worst_joint == 3
    assert run.max_abs_error[3] == pytest.approx(0.0361, abs=5e-4)
    np.testing.assert_allclose(run.peak_torque, [233, 386, 87, 38, 38, 37], atol=1.0)
    assert run.ok(0.05)
    assert not run.diverged and run.updates_saturated.sum() == 0
    assert run.t[-1] == pytest.approx(0.5)
    assert run.n_updates == run.t.size  # one update per 0.1 ms physics step


def test_report_gains_at_1ms_joint6_fails(run_report, params):
    run = run_report["1ms"]
    # doc/robot.md item 4 / doc/reference.md: joint 6 error ~ 0.32 rad, torque on the 350 N m limit
    assert run.worst_joint == 5
    assert run.max_abs_error[5] == pytest.approx(0.32, abs=0.02)
    assert run.peak_torque[5] == pytest.approx(params.torque_limit[5])
    assert run.updates_saturated[5] > run.n_updates // 2
    assert not run.within_error(0.05) and not run.within_torque_limits()
    assert run.n_updates == 501
    # the torque is held: constant over each 1 ms (10 physics steps)
    held = run.tau[:-1].reshape(-1, 10, 6)
    assert np.all(held == held[:, :1])


def test_report_gains_unstable_at_1ms_stable_at_0p1ms(params, scenario):
    slow = stability_report(params, scenario.kp, scenario.kd, CONTROLLER_PERIOD)
    assert not slow.stable[5] and slow.worst_radius[5] > 1.0
    fast = stability_report(params, scenario.kp, scenario.kd, scenario.control_loop_period)
    assert fast.all_stable
    # doc/robot.md: Kd6 T / A66 ~ 8.5 where a discrete derivative loop needs well under 2
    assert scenario.kd[5] * CONTROLLER_PERIOD / inertia_matrix(params, scenario.q_di)[5, 5] == pytest.approx(8.5, abs=0.05)
    assert "UNSTABLE" in slow.describe()


def test_designed_gains_track_report_quintic_at_1ms(designed, params, scenario, reference):
    run = simulate_tracking(params, reference, designed.kp, designed.kd, t_final=scenario.t_f,
                            control_period=CONTROLLER_PERIOD, physics_step=scenario.control_loop_period)
    assert run.within_error(0.05), run.summary()
    assert run.within_torque_limits(), run.summary()
    assert np.all(run.peak_torque < params.torque_limit)


def test_scalar_reference_equals_vectorised(params, scenario, reference):
    def scalar_only(t):
        if np.ndim(t) != 0:
            raise TypeError("scalar t only")
        return reference(t)

    kw = dict(t_final=scenario.t_f, t_end=0.02, control_period=1e-3)
    a = simulate_tracking(params, reference, scenario.kp, scenario.kd, **kw)
    b = simulate_tracking(params, scalar_only, scenario.kp, scenario.kd, **kw)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)


def test_unsaturated_unstable_run_stops_as_diverged(params, scenario, reference):
    run = simulate_tracking(params, reference, scenario.kp, scenario.kd, t_final=scenario.t_f, t_end=0.5,
                            control_period=1e-3, saturate=False)
    assert run.diverged and run.t[-1] < 0.5
    assert not run.within_error(0.05)


@pytest.mark.parametrize("kwargs, match", [
    (dict(control_period=1.5e-4), "whole multiple"),
    (dict(control_period=-1e-3), "period"),
    (dict(physics_step=0.0), "period"),
    (dict(kp=np.ones(5)), "kp"),
    (dict(kd=[np.nan] * 6), "kd"),
    (dict(q0=np.ones(7)), "q0"),
    (dict(q_ref="quintic"), "q_ref"),
    (dict(t_final=0.0), "period"),
])
def test_simulate_tracking_bad_input(params, scenario, reference, kwargs, match):
    args = dict(q_ref=reference, kp=scenario.kp, kd=scenario.kd, t_final=scenario.t_f, control_period=1e-3,
                t_end=0.01)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        simulate_tracking(params, args.pop("q_ref"), args.pop("kp"), args.pop("kd"), **args)


def test_default_simulation_is_unchanged_by_the_new_options(params, scenario):
    """law pd_gravity, plant = params, no hard stops: the defaults, bit for bit."""
    ref = functools.partial(quintic, scenario.q_di, scenario.q_df, scenario.t_f)
    kw = dict(t_final=0.1, control_period=CONTROL_PERIOD, physics_step=1e-4)
    a = simulate_tracking(params, ref, scenario.kp, scenario.kd, **kw)
    b = simulate_tracking(params, ref, scenario.kp, scenario.kd, law="pd_gravity", plant=params, **kw)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)

def test_computed_torque_tracks_the_report_quintic_within_a_tenth_of_the_criterion(params, scenario, ct_gains):
    """With its own model exact, computed torque leaves only the sampling error: well inside the
    report's 0.05 rad, and inside the torque limits."""
    ref = functools.partial(quintic, scenario.q_di, scenario.q_df, scenario.t_f)
    run = simulate_tracking(params, ref, ct_gains.kp, ct_gains.kd, t_final=scenario.t_f, control_period=CONTROL_PERIOD,
                            law="computed_torque")
    assert run.within_error(TRACKING_TOLERANCE / 10), run.summary()
    assert run.within_torque_limits(), run.summary()
    assert run.law == "computed_torque"


def test_hard_stops_in_the_tracking_run_are_the_simulators(params, scenario):
    """A hold past joint 1's upper limit (0 rad): the run stops the joint on it and records the contact."""
    target = np.array(scenario.q_di)
    target[0] = 0.3

    def hold(t):
        t = np.atleast_1d(t)
        z = np.zeros((t.size, 6))
        return np.broadcast_to(target, (t.size, 6)), z, z

    run = simulate_tracking(params, hold, np.full(6, 2000.0), np.full(6, 200.0), t_final=0.3,
                            control_period=CONTROL_PERIOD, q0=scenario.q_di, hard_stops=True)
    assert run.q[:, 0].max() <= params.q_max[0]
    assert run.contacts and run.contacts[0][0] == 0
    free = simulate_tracking(params, hold, np.full(6, 2000.0), np.full(6, 200.0), t_final=0.3,
                             control_period=CONTROL_PERIOD, q0=scenario.q_di)
    assert free.q[:, 0].max() > params.q_max[0] and not free.contacts


def test_a_run_is_the_simulators_run(params, scenario, designed):
    """The run's states are ArmSimulation's, period by period, fed the run's held torques (hard
    stops on: the payload run of ``beyond``); and a start past a limit is refused, as the
    simulator refuses it, where the stops act."""
    from cea_arm_model.payload import with_payload

    plant = with_payload(params, 5.0)
    ref = functools.partial(quintic, scenario.q_di, scenario.q_df, scenario.t_f)
    run = simulate_tracking(params, ref, designed.kp, designed.kd, t_final=scenario.t_f, t_end=scenario.t_f + 0.3,
                            control_period=CONTROLLER_PERIOD, law="pd_gravity", plant=plant, hard_stops=True)
    assert run.contacts, "the 5 kg run must touch a hard stop (joint 2 saturates: doc/reference.md)"
    sim = ArmSimulation(plant, run.physics_step, 1.0 / run.physics_step, run.q[0], torque_limit=run.torque_limit)
    for k in range(1, run.t.size):
        sim.advance(run.tau[k - 1])
        assert np.array_equal(sim.q, run.q[k]) and np.array_equal(sim.qdot, run.qdot[k]), k
    # each held torque is the law at the state of its update
    for k in range(0, run.t.size, 10):
        tau, _ = law_torque(params, "pd_gravity", run.q[k], run.qdot[k], run.q_d[k], run.qdot_d[k],
                            np.zeros(6), designed.kp, designed.kd, params.torque_limit)
        np.testing.assert_array_equal(tau, run.tau[k])
    past = np.array(scenario.q_di)
    past[0] = params.q_max[0] + 0.1
    with pytest.raises(ValueError, match=r"joints \[1\] are outside the joint limits"):
        simulate_tracking(params, ref, designed.kp, designed.kd, t_final=0.01, control_period=CONTROLLER_PERIOD,
                          q0=past, hard_stops=True)
