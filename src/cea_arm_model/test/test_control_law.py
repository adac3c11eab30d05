"""The reference PD + gravity law and the controller's compiled per-update kernel.

Numbers come from identities (zero error gives G(q), the PD terms add linearly, clipping
at the limits) and from the reference itself (the kernel must give the same torque).
"""

import numpy as np
import pytest

from cea_arm_model import control_law, gravity_torque, load_params
from cea_arm_model.control_law import pd_gravity_torque, pd_gravity_update, update_kernel
from cea_arm_model.testing import check_update_against_reference

ARM = load_params()


def test_zero_error_gives_gravity_and_pd_terms_add_linearly():
    rng = np.random.default_rng(0)
    kp, kd = rng.uniform(10, 1000, 6), rng.uniform(1, 100, 6)
    limit = np.full(6, np.inf)
    for q in rng.uniform(ARM.q_min, ARM.q_max, (5, 6)):
        qd = rng.uniform(-1, 1, 6)
        g = gravity_torque(ARM, q)
        torque, saturated = pd_gravity_torque(q, qd, q, qd, g, kp, kd, limit)
        np.testing.assert_array_equal(torque, g)
        e, ed = rng.uniform(-0.01, 0.01, 6), rng.uniform(-0.1, 0.1, 6)
        torque, saturated = pd_gravity_torque(q, qd, q + e, qd + ed, g, kp, kd, limit)
        np.testing.assert_allclose(torque - g, kp * e + kd * ed, atol=1e-9)
        assert not saturated.any()


def test_saturation_clips_at_the_limits_batched():
    """A batch (N, 6) and the clipping: over-limit joints sit exactly on +-limit."""
    rng = np.random.default_rng(1)
    q = rng.uniform(ARM.q_min, ARM.q_max, (8, 6))
    e = rng.choice([-1.0, 0.0, 1.0], size=(8, 6))
    g = gravity_torque(ARM, q)
    torque, saturated = pd_gravity_torque(q, 0.0, q + e, 0.0, g, np.full(6, 1e5), np.zeros(6), ARM.torque_limit)
    np.testing.assert_array_equal(saturated, e != 0)
    np.testing.assert_array_equal(torque[e != 0], (np.sign(e) * ARM.torque_limit)[e != 0])
    np.testing.assert_array_equal(torque[e == 0], g[e == 0])


@pytest.mark.parametrize("compiled", [True, False])
def test_update_kernel_equals_the_reference(compiled):
    """The per-update kernel (compiled, and its Python source) against pd_gravity_torque on
    seeded random states, desired states from evaluate_polynomial."""
    kernel = update_kernel() if compiled else pd_gravity_update
    if kernel is None:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(0)
    kp, kd = rng.uniform(100, 1e4, 6), rng.uniform(1, 500, 6)
    limit = ARM.torque_limit
    check_update_against_reference(lambda state, coeffs, t, g, out: kernel(state, coeffs, t, g, kp, kd, limit, out),
                                   ARM, rng, kp, kd, limit)


def test_kernel_torque_is_bit_identical_given_the_same_desired_state():
    """With a hold polynomial (q_d = c0 exactly, qdot_d = c1) the kernel and the reference
    perform the same floating-point operations: equal to the last bit."""
    kernel = update_kernel()
    if kernel is None:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(2)
    kp, kd = rng.uniform(100, 1e4, 6), rng.uniform(1, 500, 6)
    out = np.zeros((4, 6))
    for _ in range(20):
        state = np.stack([rng.uniform(ARM.q_min, ARM.q_max), rng.uniform(-2, 2, 6)])
        coeffs = np.zeros((6, 6))
        coeffs[0], coeffs[1] = state[0] + rng.uniform(-0.1, 0.1, 6), rng.uniform(-1, 1, 6)
        g = gravity_torque(ARM, state[0])
        kernel(state, coeffs, 0.0, g, kp, kd, ARM.torque_limit, out)
        torque, _ = pd_gravity_torque(state[0], state[1], coeffs[0], coeffs[1], g, kp, kd, ARM.torque_limit)
        np.testing.assert_array_equal(out[0], torque)


def test_without_numba_there_is_no_kernel(monkeypatch):
    monkeypatch.setattr(control_law.backend, "_kernels", None)
    monkeypatch.setattr(update_kernel, "_kernel", control_law.backend._UNSET)
    assert update_kernel() is None
