"""The control laws' per-update objects (the controller runs them): gravity compensation, PD
terms, saturation, both paths of the per-update call, parameter checks."""

import numpy as np
import pytest

from cea_arm_model.control_law import (
    ComputedTorqueLaw,
    PdGravityLaw,
    check_gains,
    check_limits,
    gravity_function,
    make_law,
)
from cea_arm_model import gravity_torque, load_params
from cea_arm_model.testing import check_update_against_reference

ARM = load_params()


def _random_q(rng, n):
    return rng.uniform(ARM.q_min, ARM.q_max, (n, 6))


def test_gravity_function_equals_the_models_gravity_torque():
    rng = np.random.default_rng(0)
    g = gravity_function(ARM)
    for q in _random_q(rng, 20):
        np.testing.assert_allclose(g(q), gravity_torque(ARM, q), rtol=1e-12, atol=1e-10)


def test_zero_error_gives_gravity_and_pd_terms_add_linearly():
    rng = np.random.default_rng(0)
    kp, kd = rng.uniform(10, 1000, 6), rng.uniform(1, 100, 6)
    law = PdGravityLaw(kp, kd, ARM.torque_limit * 100, gravity_function(ARM))
    for q in _random_q(rng, 5):
        qd = rng.uniform(-1, 1, 6)
        out = law.evaluate(q, qd, q, qd)
        np.testing.assert_allclose(out.torque, gravity_torque(ARM, q), atol=1e-10)
        e, ed = rng.uniform(-0.01, 0.01, 6), rng.uniform(-0.1, 0.1, 6)
        out = law.evaluate(q, qd, q + e, qd + ed)
        np.testing.assert_allclose(out.torque - gravity_torque(ARM, q), kp * e + kd * ed, atol=1e-9)
        assert not out.saturated.any()


def test_saturation_clips_at_the_limits_and_flags_the_joints():
    q = (ARM.q_min + ARM.q_max) / 2
    law = PdGravityLaw(np.full(6, 1e5), np.zeros(6), ARM.torque_limit, gravity_function(ARM))
    e = np.array([1.0, -1.0, 0.0, 1.0, -1.0, 0.0])
    out = law.evaluate(q, np.zeros(6), q + e, np.zeros(6))
    np.testing.assert_array_equal(out.saturated, e != 0)
    np.testing.assert_allclose(out.torque[e != 0], np.sign(e[e != 0]) * ARM.torque_limit[e != 0])
    np.testing.assert_allclose(out.torque[e == 0], gravity_torque(ARM, q)[e == 0], atol=1e-10)


@pytest.mark.parametrize("fn, values, match", [
    (check_gains, [1.0] * 5, r"kp: expected shape \(6,\), got \(5,\) \(5 values for 6 joints\)"),
    (check_gains, [1.0] * 5 + [-1.0], "must be >= 0"),
    (check_gains, [1.0] * 5 + [float("nan")], "NaN"),
    (check_limits, [1.0] * 5 + [0.0], "must be > 0"),
    (check_gains, ["a"] * 6, r"kp: expected numbers, got list \(could not convert"),
])
def test_bad_parameters_are_refused(fn, values, match):
    with pytest.raises(ValueError, match=match):
        fn(values, "kp")


@pytest.mark.parametrize("compiled", [True, False])
def test_update_equals_the_reference_law(compiled, monkeypatch):
    """PdGravityLaw.update (the compiled kernel, or the numpy path without numba) against
    cea_arm_model.control_law.pd_gravity_torque on the desired state of the polynomial."""
    rng = np.random.default_rng(0)
    gravity = gravity_function(ARM)
    law = PdGravityLaw(rng.uniform(100, 1e4, 6), rng.uniform(1, 500, 6), ARM.torque_limit, gravity)
    if compiled and law._kernel is None:
        pytest.skip("numba not installed")
    if not compiled:
        monkeypatch.setattr(law, "_kernel", None)
    check_update_against_reference(lambda state, coeffs, t, g, out: law.update(state, coeffs, t, out),
                                   ARM, rng, law.kp, law.kd, law.torque_limits)


@pytest.mark.parametrize("compiled", [True, False])
def test_computed_torque_update_equals_the_reference_law(compiled, monkeypatch):
    """ComputedTorqueLaw.update (the compiled kernel, or the numpy path without numba) against
    cea_arm_model.control_law.computed_torque with A, C, G from the model, qddot_d fed forward."""
    rng = np.random.default_rng(1)
    law = ComputedTorqueLaw(ARM, rng.uniform(100, 1e5, 6), rng.uniform(10, 500, 6), ARM.torque_limit)
    if compiled and law._kernel is None:
        pytest.skip("numba not installed")
    if not compiled:
        monkeypatch.setattr(law, "_kernel", None)
    check_update_against_reference(lambda state, coeffs, t, g, out: law.update(state, coeffs, t, out),
                                   ARM, rng, law.kp, law.kd, law.torque_limits, law="computed_torque")


def test_make_law_builds_the_named_law_from_its_parameters():
    values = {"kp": [1.0] * 6, "kd": [2.0] * 6, "computed_torque_kp": [3.0] * 6, "computed_torque_kd": [4.0] * 6,
              "torque_limits": ARM.torque_limit.tolist()}
    pd = make_law("pd_gravity", ARM, values)
    ct = make_law("computed_torque", ARM, values)
    assert isinstance(pd, PdGravityLaw) and pd.name == "pd_gravity" and pd.kp[0] == 1.0
    assert isinstance(ct, ComputedTorqueLaw) and ct.name == "computed_torque" and ct.kp[0] == 3.0 and ct.kd[0] == 4.0
    with pytest.raises(ValueError, match="law: must be one of"):
        make_law("pid", ARM, values)


@pytest.mark.parametrize("law_name", ["pd_gravity", "computed_torque"])
def test_read_only_or_fortran_inputs_compile_no_new_kernel(law_name):
    """A read-only coefficient view, a Fortran-ordered state and read-only gains reach the
    kernel as the C-contiguous writable arrays it was warmed with: no new specialization
    (which numba would compile inside the 1 kHz call), and the same result."""
    from cea_arm_model import backend

    if backend.kernels() is None:
        pytest.skip("numba not installed: numpy path only")
    rng = np.random.default_rng(3)
    values = {"kp": rng.uniform(10, 100, 6), "kd": rng.uniform(1, 10, 6), "computed_torque_kp": rng.uniform(10, 100, 6),
              "computed_torque_kd": rng.uniform(1, 10, 6), "torque_limits": ARM.torque_limit}
    law = make_law(law_name, ARM, values)
    state = np.ascontiguousarray(np.stack([ARM.q_mid, rng.uniform(-1, 1, 6)]))
    coeffs = np.ascontiguousarray(rng.uniform(-1, 1, (6, 6)))
    expected = np.zeros((4, 6))
    law.update(state, coeffs, 0.01, expected)
    before = len(law._kernel.signatures)

    table = np.frombuffer(np.concatenate([coeffs.ravel(), coeffs.ravel()]).tobytes()).reshape(2, 6, 6)
    assert not table.flags.writeable
    fortran = np.asfortranarray(state)
    assert not fortran.flags.c_contiguous
    for name in ("kp", "kd", "torque_limits"):
        frozen = getattr(law, name).copy()
        frozen.flags.writeable = False
        setattr(law, name, frozen)
    out = np.zeros((4, 6))
    law.update(fortran, table[1], 0.01, out)
    assert len(law._kernel.signatures) == before, law._kernel.signatures
    np.testing.assert_array_equal(out, expected)
