"""Computed torque (reference law, compiled per-update kernel, gain design) and a payload on
the simulated arm (``payload.with_payload``); its closed loop is tested in cea_arm_report.

Expected numbers come from identities (the law with an exact model and zero error is the
inverse dynamics plus friction; a zero payload is the nominal arm), from independent
computations (finite differences of the payload point's position for its Jacobian; scipy's
matrix exponential for the discrete poles) or from the criteria themselves.
"""

import numpy as np
import pytest
from scipy.linalg import expm

from cea_arm_model import (
    CONTROL_PERIOD,
    forward_kinematics,
    gravity_torque,
    inertia_matrix,
    inverse_dynamics,
)
from cea_arm_model import control_law
from cea_arm_model.control_design import axis_inertia_range, design_pd_gains
from cea_arm_model.control_law import computed_torque, computed_torque_kernel, computed_torque_update
from cea_arm_model.payload import with_payload
from cea_arm_model.testing import check_update_against_reference


@pytest.fixture(scope="module")
def ct_gains(params):
    return design_pd_gains(params, CONTROL_PERIOD, law="computed_torque")


# ------------------------------------------------------------------------------ payload
def _point_jacobian(params, q, p_tool, h=1e-6):
    """Linear Jacobian (3, 6) of the point p_tool (tool frame) by central differences of g_0E."""
    ph = np.append(p_tool, 1.0)
    jac = np.empty((3, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        jac[:, j] = ((forward_kinematics(params, q + dq) @ ph)[:3] - (forward_kinematics(params, q - dq) @ ph)[:3]) / (2 * h)
    return jac


@pytest.mark.parametrize("mass, position", [(2.0, [0.0, 0.0, 0.0]), (3.5, [0.05, -0.02, 0.1])])
def test_payload_adds_a_point_mass_to_a_and_g(params, rng, mass, position):
    """A_p - A = m Jv_p^T Jv_p and G_p - G = -m Jv_p^T g for the point's own Jacobian (finite
    differences of its position): mass, first moment and parallel-axis inertia all right."""
    loaded = with_payload(params, mass, position)
    assert loaded.mass[5] == params.mass[5] + mass
    for q in rng.uniform(params.q_min, params.q_max, (5, 6)):
        jv = _point_jacobian(params, q, np.array(position))
        np.testing.assert_allclose(inertia_matrix(loaded, q) - inertia_matrix(params, q), mass * jv.T @ jv, atol=1e-8)
        np.testing.assert_allclose(gravity_torque(loaded, q) - gravity_torque(params, q),
                                   -mass * jv.T @ params.gravity, atol=1e-7)
    assert np.all(np.linalg.eigvalsh(loaded.inertia_com[5]) > 0)


def test_zero_payload_is_the_nominal_arm(params):
    assert with_payload(params, 0.0, [0.3, 0.0, 0.0]) is params


@pytest.mark.parametrize("mass, position, match", [
    (-1.0, [0, 0, 0], "payload mass: must be a finite mass >= 0 kg, got -1.0"),
    (float("nan"), [0, 0, 0], "payload mass: must be a finite mass >= 0 kg, got nan"),
    (float("inf"), [0, 0, 0], "payload mass"),
    ("heavy", [0, 0, 0], "payload mass: expected a number"),
    (1.0, [0, 0], r"payload position: expected 3 values .* got shape \(2,\)"),
    (1.0, [0, float("nan"), 0], "payload position: holds NaN"),
])
def test_non_physical_payloads_are_refused(params, mass, position, match):
    with pytest.raises(ValueError, match=match):
        with_payload(params, mass, position)


# ------------------------------------------------------------------------------ the law
def test_exact_tracking_gives_the_inverse_dynamics_plus_friction(params, rng):
    """Zero error: A qdd_d + C + G + Fv qdot, which recursive Newton-Euler gives independently."""
    kp, kd, limit = rng.uniform(10, 1e4, 6), rng.uniform(1, 100, 6), np.full(6, np.inf)
    for q in rng.uniform(params.q_min, params.q_max, (5, 6)):
        qd, qdd = rng.uniform(-1, 1, 6), rng.uniform(-5, 5, 6)
        a = inertia_matrix(params, q)
        bias = inverse_dynamics(params, q, qd, np.zeros(6)) + params.viscous_friction * qd
        torque, saturated = computed_torque(q, qd, q, qd, qdd, a, bias, kp, kd, limit)
        np.testing.assert_allclose(torque, inverse_dynamics(params, q, qd, qdd) + params.viscous_friction * qd,
                                   rtol=1e-10, atol=1e-9)
        assert not saturated.any()
        e = rng.uniform(-0.01, 0.01, 6)
        torque_e, _ = computed_torque(q, qd, q + e, qd, qdd, a, bias, kp, kd, limit)
        np.testing.assert_allclose(torque_e - torque, a @ (kp * e), atol=1e-9)


@pytest.mark.parametrize("compiled", [True, False])
def test_computed_torque_kernel_equals_the_reference(params, compiled):
    """The per-update kernel (compiled, and its Python source) against computed_torque with A from
    the Jacobians and C + G + friction, on seeded random states and polynomial segments."""
    kernel = computed_torque_kernel()
    if kernel is None:
        pytest.skip("numba not installed")
    fn = kernel if compiled else computed_torque_update
    from cea_arm_model import backend

    pv = backend.kernels().pack(params)
    rng = np.random.default_rng(0)
    kp, kd = rng.uniform(100, 1e5, 6), rng.uniform(10, 500, 6)
    limit, friction, scratch = params.torque_limit, np.array(params.viscous_friction), np.zeros((2, 6))
    check_update_against_reference(
        lambda state, coeffs, t, g, out: fn(pv, state, coeffs, t, kp, kd, friction, limit, out, scratch),
        params, rng, kp, kd, limit, law="computed_torque")


def test_without_numba_there_is_no_computed_torque_kernel(monkeypatch):
    monkeypatch.setattr(control_law.backend, "_kernels", None)
    monkeypatch.setattr(computed_torque_kernel, "_kernel", control_law.backend._UNSET)
    assert computed_torque_kernel() is None


# ------------------------------------------------------------------------------ gain design
def test_computed_torque_gains_meet_the_design_criteria(params, ct_gains):
    """Independent check of the discrete poles: the ZOH of r qddot = u by the augmented matrix
    exponential, closed with u = -Kp q - Kd qdot, over the ratio range; and the torque cap."""
    assert ct_gains.law == "computed_torque"
    t = CONTROL_PERIOD
    for j in range(6):
        for r in np.geomspace(ct_gains.inertia_min[j], ct_gains.inertia_max[j], 7):
            for scale, check_damping in ((1.0, True), (ct_gains.gain_margin, False)):
                aug = np.zeros((3, 3))
                aug[0, 1], aug[1, 2] = 1.0, 1.0 / r
                phi = expm(aug * t)
                ad, bd = phi[:2, :2], phi[:2, 2]
                z = np.linalg.eigvals(ad - np.outer(bd, scale * np.array([ct_gains.kp[j], ct_gains.kd[j]])))
                assert np.all(np.abs(z) < 1.0), (j, r, scale, z)
                if check_damping:
                    s = np.log(z.astype(complex)) / t
                    assert np.all(-s.real / np.abs(s) >= ct_gains.zeta_min - 1e-6), (j, r, s)
    _, j_max = axis_inertia_range(params)
    feedback = j_max * (1 + ct_gains.inertia_margin) * ct_gains.kp * ct_gains.saturation_error
    assert np.all(feedback <= params.torque_limit * (1 + 1e-9)), feedback
    assert "Computed-torque gains designed for T = 1 ms" in ct_gains.describe()


def test_unknown_law_is_refused(params):
    with pytest.raises(ValueError, match=r"law: must be one of \['pd_gravity', 'computed_torque'\], got 'pid'"):
        design_pd_gains(params, CONTROL_PERIOD, law="pid")
