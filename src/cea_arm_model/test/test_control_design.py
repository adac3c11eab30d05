"""Sampled PD gain design and the stability of gains for a period (doc/robot.md item 4; the
tracking runs of report Q20 are tested in cea_arm_report).

Expected numbers come from doc/reference.md / doc/robot.md (Q20 rows) or from an independent
computation (scipy's matrix exponential, numpy's eigenvalues).
"""

import numpy as np
import pytest
from scipy.linalg import expm

from cea_arm_model import READY, design_pd_gains, inertia_matrix, stability_report
from cea_arm_model.control_design import axis_inertia_range, axis_zoh, closed_loop_poles, damping_ratio

CONTROLLER_PERIOD = 1e-3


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


def test_axis_inertia_range_contains_reference_diagonal(params):
    j_min, j_max = axis_inertia_range(params)
    diag = inertia_matrix(params, params.configuration(READY)).diagonal()  # at q_di  # doc/reference.md: (8.0389, ..., 0.0590)
    assert np.all(j_min <= diag + 1e-12) and np.all(diag <= j_max + 1e-12)
    # joints 3-6: A_jj does not depend on q (doc/reference.md diagonal entries)
    np.testing.assert_allclose(j_min[2:], [1.0100, 0.1190, 0.0690, 0.0590], atol=1e-4)
    np.testing.assert_allclose(j_max[2:], j_min[2:], rtol=1e-9)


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
