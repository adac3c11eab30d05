"""Polynomials in time: the rest-to-rest quintic time scaling and joint trajectory segments.

Every quintic of the project comes from here:

* ``blend(s)``: the report's time scaling ``r(s) = 10 s^3 - 15 s^4 + 6 s^5`` on
  s in [0, 1] (r(0) = 0, r(1) = 1, r' and r'' zero at both ends), with its derivatives;
  ``cea_arm_model.quintic`` (joint moves) and the speed ramps of the Cartesian line use it,
  the latter with its integral ``blend_integral``.
* segment polynomials ``q(t) = sum_k c_k t^k`` (coefficients (6, n): rows the powers 0..5
  of t, columns the n joints) meeting boundary conditions at t = 0 and t = T: quintic
  (q, qdot, qddot), cubic (q, qdot), linear (q), a hold; ``evaluate_polynomial`` gives
  (q, qdot, qddot) at one t.
* the same segments in endpoint form: ``SegmentForm.matrix(T)`` is the (6, K) matrix C
  with the coefficients = C @ E, E (K, n) the segment's boundary values stacked, so the
  controller builds a segment from two points when it reaches it, not every segment of a
  trajectory when it arrives.

The rest-to-rest quintic of q0 -> q1 in T is ``quintic_coefficients(q0, 0, 0, q1, 0, 0, T)``,
that is ``q0 + r(t / T) (q1 - q0)``; ``blend`` evaluates the same polynomial in its
normalised form. Times [s]; q in the unit of the caller (rad for joints).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Peak of |r''(s)| for r(s) = 10 s^3 - 15 s^4 + 6 s^5, reached at s = 1/2 +- sqrt(3)/6.
QUINTIC_PEAK_ACCEL = 10.0 / np.sqrt(3.0)


def blend(s):
    """r(s) = 10 s^3 - 15 s^4 + 6 s^5 and its derivatives r'(s), r''(s) (same shape as s).

    ``s`` the normalised time in [0, 1] (not clamped here).
    """
    r = 10 * s**3 - 15 * s**4 + 6 * s**5
    dr = 30 * s**2 - 60 * s**3 + 30 * s**4
    ddr = 60 * s - 180 * s**2 + 120 * s**3
    return r, dr, ddr


def blend_integral(s):
    """R(s) = integral of r from 0 to s = 2.5 s^4 - 3 s^5 + s^6 (R(1) = 1/2)."""
    return 2.5 * s**4 - 3 * s**5 + s**6


class PolynomialSample(NamedTuple):
    """A polynomial's value and first two time derivatives at one t, each (n,)."""

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray


def quintic_coefficients(q0, v0, a0, q1, v1, a1, duration: float) -> np.ndarray:
    """Coefficients c (6, n) of q(t) = sum_k c_k t^k meeting q, qdot, qddot at t = 0, T."""
    T = duration
    h = q1 - q0 - v0 * T - 0.5 * a0 * T**2
    hv = v1 - v0 - a0 * T
    ha = a1 - a0
    c3 = (10 * h - 4 * hv * T + 0.5 * ha * T**2) / T**3
    c4 = (-15 * h + 7 * hv * T - ha * T**2) / T**4
    c5 = (6 * h - 3 * hv * T + 0.5 * ha * T**2) / T**5
    return np.stack([q0, v0, 0.5 * a0, c3, c4, c5])


def cubic_coefficients(q0, v0, q1, v1, duration: float) -> np.ndarray:
    """Coefficients c (6, n) (c4 = c5 = 0) of the cubic meeting q, qdot at t = 0, T."""
    T = duration
    dq = q1 - q0
    c2 = (3 * dq - (2 * v0 + v1) * T) / T**2
    c3 = (-2 * dq + (v0 + v1) * T) / T**3
    z = np.zeros_like(q0)
    return np.stack([q0, v0, c2, c3, z, z])


def linear_coefficients(q0, q1, duration: float) -> np.ndarray:
    """Coefficients c (6, n) of the straight line from q0 (t = 0) to q1 (t = T)."""
    z = np.zeros_like(q0)
    return np.stack([q0, (q1 - q0) / duration, z, z, z, z])


def hold_coefficients(q) -> np.ndarray:
    """Coefficients (6, n) of standing still at ``q`` (n,)."""
    coeffs = np.zeros((6, len(q)))
    coeffs[0] = q
    return coeffs


class SegmentForm:
    """A segment kind in endpoint form: its coefficients (6, n) are ``matrix(T)`` @ E.

    E (K, n) stacks the boundary values in the order of the coefficient function's
    arguments: q0, q1 (linear); q0, v0, q1, v1 (cubic); q0, v0, a0, q1, v1, a1 (quintic),
    so that two consecutive points' fields, stored point after point, are E as they lie in
    memory. The form is derived from the coefficient function (its coefficients are linear
    in the boundary values), so both give the same polynomial.
    """

    def __init__(self, coefficients, orders):
        """``coefficients(*boundary values, T)`` -> (6, n); ``orders``: the derivative order
        of each boundary value (0 q, 1 v, 2 a), e.g. (0, 1, 2, 0, 1, 2) for quintic_coefficients."""
        # Column j: the coefficients at T = 1 of boundary value j alone set to 1, (6, K).
        self._unit = coefficients(*np.eye(len(orders)), 1.0)
        # In seconds, c_k of value j scales as T^(order_j - k) (time normalised by T).
        self._exponents = np.asarray(orders, dtype=float)[None, :] - np.arange(6.0)[:, None]
        self.rows = len(orders)

    def matrix(self, duration: float) -> np.ndarray:
        """(6, K) C with the coefficients of the segment of ``duration`` T [s] = C @ E."""
        return self._unit * np.power(float(duration), self._exponents)


#: The segment kinds of ``linear_coefficients``, ``cubic_coefficients`` and ``quintic_coefficients``.
LINEAR_FORM = SegmentForm(linear_coefficients, (0, 0))
CUBIC_FORM = SegmentForm(cubic_coefficients, (0, 1, 0, 1))
QUINTIC_FORM = SegmentForm(quintic_coefficients, (0, 1, 2, 0, 1, 2))


def point_coefficients(q, v, a) -> np.ndarray:
    """Coefficients (6, n) whose value at t = 0 is (q, v, a)."""
    coeffs = np.zeros((6, len(q)))
    coeffs[0], coeffs[1], coeffs[2] = q, v, 0.5 * np.asarray(a)
    return coeffs


def evaluate_polynomial(coeffs: np.ndarray, t: float) -> PolynomialSample:
    """(q, qdot, qddot) of sum_k c_k t^k at ``t`` [s], coeffs (6, n): one (3, 6) @ (6, n) product."""
    t = float(t)
    t2 = t * t
    t3 = t2 * t
    basis = np.array([
        [1.0, t, t2, t3, t2 * t2, t3 * t2],
        [0.0, 1.0, 2.0 * t, 3.0 * t2, 4.0 * t3, 5.0 * t2 * t2],
        [0.0, 0.0, 2.0, 6.0 * t, 12.0 * t2, 20.0 * t3],
    ])
    q, qd, qdd = basis @ coeffs
    return PolynomialSample(q, qd, qdd)
