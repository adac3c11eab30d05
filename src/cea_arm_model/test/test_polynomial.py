"""The polynomial module: segment polynomials meet their boundary conditions, the quintic
time scaling r(s) is the rest-to-rest quintic segment, and its integral and peak are right.

Numbers come from identities (boundary conditions, finite differences, r(0) = 0, r(1) = 1).
"""

import numpy as np
import pytest

from cea_arm_model import quintic
from cea_arm_model.polynomial import (
    CUBIC_FORM,
    LINEAR_FORM,
    QUINTIC_FORM,
    QUINTIC_PEAK_ACCEL,
    blend,
    blend_integral,
    cubic_coefficients,
    evaluate_polynomial,
    hold_coefficients,
    linear_coefficients,
    point_coefficients,
    quintic_coefficients,
)


def _random_state(rng, scale=1.0):
    return rng.uniform(-scale, scale, 6)


def _fd_check(coeffs, duration):
    """qdot and qddot of the polynomial agree with central differences of q and qdot."""
    h = 1e-6
    for t in np.linspace(0.1, 0.9, 5) * duration:
        s = evaluate_polynomial(coeffs, t)
        sp, sm = evaluate_polynomial(coeffs, t + h), evaluate_polynomial(coeffs, t - h)
        np.testing.assert_allclose((sp.q - sm.q) / (2 * h), s.qdot, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose((sp.qdot - sm.qdot) / (2 * h), s.qddot, rtol=1e-6, atol=1e-5)


def test_quintic_segment_meets_all_six_boundary_conditions():
    rng = np.random.default_rng(0)
    q0, v0, a0, q1, v1, a1 = (_random_state(rng) for _ in range(6))
    T = 0.37
    c = quintic_coefficients(q0, v0, a0, q1, v1, a1, T)
    s0, s1 = evaluate_polynomial(c, 0.0), evaluate_polynomial(c, T)
    for got, want in ((s0.q, q0), (s0.qdot, v0), (s0.qddot, a0), (s1.q, q1), (s1.qdot, v1), (s1.qddot, a1)):
        np.testing.assert_allclose(got, want, atol=1e-12)
    _fd_check(c, T)


@pytest.mark.parametrize("form, orders", [(QUINTIC_FORM, (0, 1, 2, 0, 1, 2)), (CUBIC_FORM, (0, 1, 0, 1)),
                                          (LINEAR_FORM, (0, 0))])
@pytest.mark.parametrize("T", [1e-5, 0.37, 20.0])
def test_endpoint_form_meets_the_boundary_conditions_it_is_given(form, orders, T):
    """matrix(T) @ E, E the boundary values in argument order, meets them at t = 0 and T
    (q, and qdot / qddot where the form has them), for short and long segments."""
    rng = np.random.default_rng(1)
    E = np.stack([_random_state(rng) for _ in orders])
    c = form.matrix(T) @ E
    half = len(orders) // 2
    for end, t in ((0, 0.0), (1, T)):
        sample = evaluate_polynomial(c, t)
        for k, got in enumerate((sample.q, sample.qdot, sample.qddot)[:half]):
            want = E[end * half + k]
            np.testing.assert_allclose(got * T**k, want * T**k, atol=1e-10 * max(1.0, T**2))
    if len(orders) == 2:  # linear: constant velocity
        np.testing.assert_allclose(evaluate_polynomial(c, T / 3).qdot, (E[1] - E[0]) / T, rtol=1e-9)
    if T > 1e-3:  # the differences' step (1e-6 s) must be small against the segment
        _fd_check(c, T)


def test_cubic_segment_meets_positions_and_velocities():
    rng = np.random.default_rng(0)
    q0, v0, q1, v1 = (_random_state(rng) for _ in range(4))
    T = 0.25
    c = cubic_coefficients(q0, v0, q1, v1, T)
    s0, s1 = evaluate_polynomial(c, 0.0), evaluate_polynomial(c, T)
    for got, want in ((s0.q, q0), (s0.qdot, v0), (s1.q, q1), (s1.qdot, v1)):
        np.testing.assert_allclose(got, want, atol=1e-12)
    # A cubic has a constant third derivative: qddot is linear in time.
    mid = evaluate_polynomial(c, T / 2).qddot
    np.testing.assert_allclose(mid, (s0.qddot + s1.qddot) / 2, atol=1e-9)
    _fd_check(c, T)


def test_linear_segment_is_a_straight_line():
    rng = np.random.default_rng(0)
    q0, q1 = _random_state(rng), _random_state(rng)
    c = linear_coefficients(q0, q1, 2.0)
    np.testing.assert_allclose(evaluate_polynomial(c, 0.5).q, q0 + 0.25 * (q1 - q0), atol=1e-12)
    np.testing.assert_allclose(evaluate_polynomial(c, 1.3).qdot, (q1 - q0) / 2.0, atol=1e-12)
    np.testing.assert_allclose(evaluate_polynomial(c, 1.3).qddot, 0.0, atol=1e-12)


def test_blend_is_the_rest_to_rest_quintic_segment():
    """r(s) equals the quintic segment from 0 to 1 in T = 1 with zero end velocities and
    accelerations, and so does cea_arm_model.quintic scaled to any duration."""
    c = quintic_coefficients(np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1), np.zeros(1), np.zeros(1), 1.0)
    np.testing.assert_allclose(c[:, 0], [0, 0, 0, 10, -15, 6], atol=1e-12)
    s = np.linspace(0.0, 1.0, 41)
    r, dr, ddr = blend(s)
    for k, sk in enumerate(s):
        seg = evaluate_polynomial(c, sk)
        np.testing.assert_allclose([r[k], dr[k], ddr[k]], [seg.q[0], seg.qdot[0], seg.qddot[0]], atol=1e-12)
    rng = np.random.default_rng(0)
    q0, q1, T = _random_state(rng), _random_state(rng), 0.7
    c = quintic_coefficients(q0, np.zeros(6), np.zeros(6), q1, np.zeros(6), np.zeros(6), T)
    q, qd, qdd = quintic(q0, q1, T, s * T)
    for k, sk in enumerate(s):
        seg = evaluate_polynomial(c, sk * T)
        np.testing.assert_allclose(q[k], seg.q, atol=1e-12)
        np.testing.assert_allclose(qd[k], seg.qdot, atol=1e-11)
        np.testing.assert_allclose(qdd[k], seg.qddot, atol=1e-10)


def test_blend_integral_and_peak_acceleration():
    s = np.linspace(0.0, 1.0, 2001)
    r, _, ddr = blend(s)
    # trapezoidal integral of r against R
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(s))])
    np.testing.assert_allclose(blend_integral(s), integral, atol=1e-7)
    assert blend_integral(1.0) == pytest.approx(0.5)
    peak = 0.5 - np.sqrt(3.0) / 6.0
    assert abs(blend(peak)[2]) == pytest.approx(QUINTIC_PEAK_ACCEL, rel=1e-12)
    assert np.abs(ddr).max() <= QUINTIC_PEAK_ACCEL * (1 + 1e-12)


def test_hold_and_point_coefficients():
    rng = np.random.default_rng(0)
    q, v, a = _random_state(rng), _random_state(rng), _random_state(rng)
    held = evaluate_polynomial(hold_coefficients(q), 3.0)
    np.testing.assert_array_equal(held.q, q)
    np.testing.assert_array_equal(held.qdot, 0.0)
    at0 = evaluate_polynomial(point_coefficients(q, v, a), 0.0)
    for got, want in zip(at0, (q, v, a)):
        np.testing.assert_allclose(got, want, atol=1e-15)
