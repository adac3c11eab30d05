"""Sampled PD gain design and tracking simulation (report Q20, doc/robot.md item 4).

Expected numbers come from doc/reference.md / doc/robot.md (Q20 rows) or from an independent
computation (scipy's matrix exponential, numpy's eigenvalues).
"""

import functools
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from cea_arm_model import (
    ParamsError,
    design_pd_gains,
    inertia_matrix,
    load_report_scenario,
    quintic,
    simulate_tracking,
    stability_report,
)
from cea_arm_model.control_design import axis_inertia_range, axis_zoh, closed_loop_poles, damping_ratio

CONTROLLER_PERIOD = 1e-3


@pytest.fixture(scope="module")
def scenario():
    return load_report_scenario()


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


@pytest.fixture(scope="module")
def designed(params):
    return design_pd_gains(params, CONTROLLER_PERIOD)


# ----------------------------------------------------------------------------- discrete model
@pytest.mark.parametrize("inertia, friction, period", [(0.059, 10.0, 1e-3), (8.0, 10.0, 1e-4), (1.0, 0.0, 1e-3)])
def test_axis_zoh_matches_matrix_exponential(inertia, friction, period):
    # independent: ZOH by the augmented matrix exponential expm([[A, B], [0, 0]] T)
    a_c = np.array([[0.0, 1.0], [0.0, -friction / inertia]])
    b_c = np.array([[0.0], [1.0 / inertia]])
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2:] = a_c, b_c
    phi = expm(aug * period)
    ad, bd = axis_zoh(inertia, friction, period)
    np.testing.assert_allclose(ad, phi[:2, :2], rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(bd, phi[:2, 2], rtol=1e-9, atol=1e-18)


def test_closed_loop_poles_match_eigenvalues():
    rng = np.random.default_rng(0)
    for _ in range(20):
        j, kp, kd = rng.uniform(0.05, 10), rng.uniform(10, 1e4), rng.uniform(1, 1e3)
        ad, bd = axis_zoh(j, 10.0, 1e-3)
        m = ad - np.outer(bd, [kp, kd])
        expected = np.sort_complex(np.linalg.eigvals(m))
        got = np.sort_complex(closed_loop_poles(j, 10.0, kp, kd, 1e-3))
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_damping_ratio_of_mapped_continuous_poles():
    # identity: z = exp(s T) for s = w (-zeta +- i sqrt(1 - zeta^2)) has damping zeta
    for zeta in (0.2, 0.6, 0.9):
        s = 100.0 * (-zeta + 1j * np.sqrt(1 - zeta**2))
        assert damping_ratio(np.exp(s * 1e-3)) == pytest.approx(zeta, abs=1e-12)
    assert damping_ratio(np.array([0.5]))[0] == pytest.approx(1.0)
    assert damping_ratio(np.array([1.5]))[0] < 0


def test_axis_inertia_range_contains_reference_diagonal(params, scenario):
    j_min, j_max = axis_inertia_range(params)
    diag = inertia_matrix(params, scenario.q_di).diagonal()  # doc/reference.md: (8.0389, ..., 0.0590)
    assert np.all(j_min <= diag + 1e-12) and np.all(diag <= j_max + 1e-12)
    # joints 3-6: A_jj does not depend on q (doc/reference.md diagonal entries)
    np.testing.assert_allclose(j_min[2:], [1.0100, 0.1190, 0.0690, 0.0590], atol=1e-4)
    np.testing.assert_allclose(j_max[2:], j_min[2:], rtol=1e-9)


# ----------------------------------------------------------------------------- Q20, report's gains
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


# ----------------------------------------------------------------------------- designed gains
def test_designed_gains_stable_with_margins_at_1ms(designed, params):
    stab = stability_report(params, designed.kp, designed.kd, CONTROLLER_PERIOD,
                            inertia_range=np.stack([designed.inertia_min, designed.inertia_max]))
    assert stab.all_stable and np.all(stab.worst_radius < 1.0)
    np.testing.assert_allclose(stab.worst_radius, designed.worst_radius)
    # stability over the plain box range, and with both gains doubled (the gain margin)
    assert stability_report(params, designed.kp, designed.kd, CONTROLLER_PERIOD).all_stable
    doubled = stability_report(params, designed.gain_margin * designed.kp, designed.gain_margin * designed.kd,
                               CONTROLLER_PERIOD, inertia_range=np.stack([designed.inertia_min, designed.inertia_max]))
    assert doubled.all_stable
    assert np.all(designed.min_damping >= designed.zeta_min - 1e-9)
    assert np.all(designed.kp <= designed.kp_cap * (1 + 1e-12))
    assert "Kp" in designed.describe()


def test_designed_gains_track_report_quintic_at_1ms(designed, params, scenario, reference):
    run = simulate_tracking(params, reference, designed.kp, designed.kd, t_final=scenario.t_f,
                            control_period=CONTROLLER_PERIOD, physics_step=scenario.control_loop_period)
    assert run.within_error(0.05), run.summary()
    assert run.within_torque_limits(), run.summary()
    assert np.all(run.peak_torque < params.torque_limit)


def test_design_is_for_the_period(params, designed):
    # a shorter period allows a stiffer joint 6 (its cap J w^2, w = 0.3 / T, binds)
    fast = design_pd_gains(params, 2e-4)
    assert fast.kp[5] > designed.kp[5]
    assert stability_report(params, fast.kp, fast.kd, 2e-4).all_stable
    # a longer one needs softer gains: the 1 ms gains are not stable at 5 ms, the 5 ms design is
    slow = design_pd_gains(params, 5e-3)
    assert not stability_report(params, designed.kp, designed.kd, 5e-3).all_stable
    assert stability_report(params, slow.kp, slow.kd, 5e-3).all_stable
    assert np.all(slow.kp <= designed.kp)


# ----------------------------------------------------------------------------- simulation details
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


@pytest.mark.parametrize("kwargs, match", [
    (dict(zeta_min=1.2), "zeta_min"),
    (dict(gain_margin=0.5), "gain_margin"),
    (dict(bandwidth_ratio=4.0), "bandwidth_ratio"),
    (dict(saturation_error=0.0), "saturation_error"),
    (dict(inertia_range=np.ones((3, 6))), "inertia_range"),
])
def test_design_bad_input(params, kwargs, match):
    with pytest.raises(ValueError, match=match):
        design_pd_gains(params, 1e-3, **kwargs)
    with pytest.raises(ValueError, match="period"):
        design_pd_gains(params, float("nan"))


# ----------------------------------------------------------------------------- scenario loader
def test_report_scenario_values(scenario):
    # doc/robot.md: the scenarios of the report
    np.testing.assert_allclose(scenario.q_i, [-np.pi / 2, 0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
    np.testing.assert_allclose(scenario.q_f, [0, np.pi / 4, 0, np.pi / 2, np.pi / 2, 0])
    np.testing.assert_allclose(scenario.kp, [5000, 8000, 5500, 800, 5500, 2500])
    np.testing.assert_allclose(scenario.kd, [1000, 1000, 500, 100, 100, 500])
    assert scenario.ik_max_iter == 100 and scenario.grid_report**6 == 4096 and scenario.grid_stated**6 == 117649
    with pytest.raises(ValueError):
        scenario.kp[0] = 1.0  # read-only


def test_report_scenario_missing_table(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text('[report.configurations]\nq_i = ["-pi/2", "0", "0", "0", "0", "0"]\n')
    with pytest.raises(ParamsError, match=r"report\.inverse_geometry"):
        load_report_scenario(path)
    packaged = Path(load_report_scenario().source).read_text()
    assert packaged.count("q_i = [") == 1
    path.write_text(packaged.replace("q_i = [", "q_i = [1.0, "))
    with pytest.raises(ParamsError, match=r"q_i: expected shape \(6,\)"):
        load_report_scenario(path)
