"""Agreement with Pinocchio built from the same ArmParams (cea_arm_model.pinocchio_model).

50 seeded random states in the joint box; tolerance 1e-9 (absolute, N m / kg m^2 / m;
relative to max(1, |qddot|) for accelerations, which reach ~1e4 rad/s^2).
"""

import numpy as np
import pytest

from cea_arm_model import (
    coriolis_torque,
    forward_dynamics,
    forward_kinematics,
    gravity_torque,
    inertia_matrix,
    jacobian,
)

pin = pytest.importorskip("pinocchio")
from cea_arm_model.pinocchio_model import build_pinocchio_model  # noqa: E402

TOL = 1e-9


@pytest.fixture(scope="module")
def arm(params):
    return build_pinocchio_model(params)


@pytest.fixture
def states(params, rng, random_states):
    return random_states(params, rng, 50)


def test_inertia_matrix(params, arm, states):
    for q in states[0]:
        a = pin.crba(arm.model, arm.data, q)
        a = np.triu(a) + np.triu(a, 1).T  # crba fills the upper triangle
        np.testing.assert_allclose(inertia_matrix(params, q), a, rtol=0, atol=TOL)


def test_coriolis(params, arm, states):
    model = arm.model.copy()
    model.gravity.linear = np.zeros(3)
    data = model.createData()
    for q, qd in zip(states[0], states[1]):
        np.testing.assert_allclose(coriolis_torque(params, q, qd), pin.rnea(model, data, q, qd, np.zeros(6)), rtol=0, atol=TOL)


def test_gravity(params, arm, states):
    for q in states[0]:
        np.testing.assert_allclose(gravity_torque(params, q), pin.computeGeneralizedGravity(arm.model, arm.data, q), rtol=0, atol=TOL)


def test_forward_dynamics(params, arm, states):
    for q, qd, tau in zip(*states):
        ref = pin.aba(arm.model, arm.data, q, qd, tau - params.viscous_friction * qd)
        np.testing.assert_allclose(forward_dynamics(params, q, qd, tau), ref, rtol=0, atol=TOL * max(1.0, np.abs(ref).max()))
    # the batched path too
    q, qd, tau = states
    ref = np.stack([pin.aba(arm.model, arm.data, *s) for s in zip(q, qd, tau - params.viscous_friction * qd)])
    np.testing.assert_allclose(forward_dynamics(params, q, qd, tau), ref, rtol=0, atol=TOL * max(1.0, np.abs(ref).max()))


def test_tool_pose_and_jacobian(params, arm, states):
    for q in states[0]:
        j = pin.computeFrameJacobian(arm.model, arm.data, q, arm.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(forward_kinematics(params, q), arm.data.oMf[arm.tool_frame_id].homogeneous, rtol=0, atol=TOL)
        np.testing.assert_allclose(jacobian(params, q), j, rtol=0, atol=TOL)


def test_model_built_from_params(params, arm):
    assert arm.model.nq == 6 and arm.model.nv == 6
    np.testing.assert_array_equal(arm.model.armature, params.reflected_inertia)
    np.testing.assert_array_equal(arm.model.gravity.linear, params.gravity)
    assert [arm.model.names[i] for i in range(1, 7)] == list(params.joint_names)
