"""Shared fixtures of the cea_arm_model tests: the packaged parameters and the report's scenarios."""

import numpy as np
import pytest

from cea_arm_model import load_params


@pytest.fixture(scope="session")
def params():
    return load_params()


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture
def random_states():
    """make(params, rng, n): n random states, see ``_random_states``."""
    return _random_states


def _random_states(params, rng, n):
    """n random (q in the joint box, qdot ~ N(0, 1) rad/s, tau ~ N(0, 100) N m), each (n, 6)."""
    q = rng.uniform(params.q_min, params.q_max, size=(n, 6))
    qd = rng.normal(size=(n, 6))
    tau = 100.0 * rng.normal(size=(n, 6))
    return q, qd, tau
