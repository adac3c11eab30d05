"""The numba kernels (fast.py) against the numpy reference path, to 1e-12.

The numpy path is forced by hiding the kernels (``backend._kernels = None``), exactly what
happens when numba cannot be imported. Tolerance 1e-12 absolute for quantities of order
1-100 (kinematics, A, G, torques); 1e-12 relative to the largest entry for accelerations.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

import cea_arm_model as cam
from cea_arm_model import backend
from cea_arm_model.inverse_kinematics import position_and_jacobian, solve_ik_position

pytest.importorskip("numba")


@pytest.fixture
def numpy_only(monkeypatch):
    """A context in which every public function takes the numpy path."""

    class _Ctx:
        def __enter__(self):
            monkeypatch.setattr(backend, "_kernels", None)

        def __exit__(self, *exc):
            monkeypatch.undo()

    return _Ctx()


def _both(numpy_only, fn):
    assert backend.kernels() is not None
    fast = fn()
    with numpy_only:
        assert backend.kernels() is None
        ref = fn()
    return fast, ref


def _close(a, b, scale=1.0):
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(scale, 1.0))


def test_single_state_kernels(params, rng, random_states, numpy_only):
    q, qd, tau = random_states(params, rng, 20)
    qdd = rng.normal(size=(20, 6))
    for i in range(20):
        for fn in (
            lambda: cam.inertia_matrix(params, q[i]),
            lambda: cam.gravity_torque(params, q[i]),
            lambda: cam.inverse_dynamics(params, q[i], qd[i], qdd[i]),
            lambda: cam.coriolis_torque(params, q[i], qd[i]),
            lambda: np.concatenate(position_and_jacobian(params, q[i]), axis=None),
        ):
            _close(*_both(numpy_only, fn))
        fast, ref = _both(numpy_only, lambda: cam.forward_dynamics(params, q[i], qd[i], tau[i]))
        _close(fast, ref, np.abs(ref).max())
        fast, ref = _both(numpy_only, lambda: np.concatenate(cam.rk4_step(params, q[i], qd[i], tau[i], 1e-3)))
        _close(fast, ref, np.abs(ref).max())


def test_batched_kernels(params, rng, random_states, numpy_only):
    q, qd, tau = random_states(params, rng, 300)
    qdd = rng.normal(size=(300, 6))
    for fn in (
        lambda: cam.inertia_matrix(params, q),
        lambda: cam.gravity_torque(params, q),
        lambda: np.concatenate([x.reshape(300, -1) for x in cam.inertia_and_gravity(params, q)], axis=1),
        lambda: cam.inverse_dynamics(params, q, qd, qdd),
        lambda: cam.inverse_dynamics(params, q, qd, qdd, gravity=False),
    ):
        _close(*_both(numpy_only, fn))
    fast, ref = _both(numpy_only, lambda: cam.forward_dynamics(params, q, qd, tau))
    _close(fast, ref, np.abs(ref).max())


def test_ik_same_on_both_paths(params, numpy_only):
    fast, ref = _both(numpy_only, lambda: solve_ik_position(params, (0.64, -0.10, 1.14), (0, 0.8, 0, 1, 2, 0), method="gradient"))
    assert fast.iterations == ref.iterations
    _close(fast.q, ref.q)


def test_bad_input_still_named_on_fast_path(params):
    q = np.zeros(6)
    bad = q.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"qdot: holds NaN.*index \(3,\)"):
        cam.forward_dynamics(params, q, bad, q)
    with pytest.raises(ValueError, match="tau: holds NaN"):
        cam.rk4_step(params, q, q, bad, 1e-3)


def test_env_switch_forces_numpy():
    code = "from cea_arm_model import backend; print(backend.kernels() is None)"
    env = dict(os.environ, CEA_ARM_MODEL_NUMBA="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "True"
