"""Every reference value of the tutorial report that the model core computes: the correct
value (the exact computation where the report is wrong), as the reproduction report prints it.

Tolerance: 0.6 units of the last printed digit (a correctly rounded print differs by at
most 0.5 unit), unless the value is exact (stated where used).
"""

import numpy as np
import pytest

from cea_arm_model import (
    forward_kinematics,
    inertia_matrix,
    jacobian,
    minimum_time,
    minimum_time_per_joint,
    rotation_to_axis_angle,
    velocity_manipulability,
)
from cea_arm_model.inverse_kinematics import solve_ik_position

PI = np.pi
Q_I = np.array([-PI / 2, 0, -PI / 2, -PI / 2, -PI / 2, -PI / 2])
Q_F = np.array([0, PI / 4, 0, PI / 2, PI / 2, 0])
QDOT = np.array([0.5, 1, -0.5, 0.5, 1, -0.5])
Q_DI = np.array([-1.0, 0, -1, -1, -1, -1])
Q_DF = np.array([0.0, 1, 0, 0, 0, 0])
MU2 = 10.1986  # kg m^2, Q14


def tol(decimals):
    """0.6 units of the last printed digit."""
    return 0.6 * 10.0**-decimals


@pytest.mark.parametrize(
    "q, position, axis, angle",
    [
        (Q_I, (-0.1, -0.7, 0.3), (-0.5774, -0.5774, 0.5774), 2.0944),
        (Q_F, (0.6364, -0.1, 1.1364), (0.2811, 0.6786, -0.6786), 2.5936),
    ],
    ids=["q_i", "q_f"],
)
def test_q4_tool_position_axis_angle(params, q, position, axis, angle):
    g = forward_kinematics(params, q)
    np.testing.assert_allclose(g[:3, 3], position, rtol=0, atol=tol(4))
    n, phi = rotation_to_axis_angle(g[:3, :3])
    np.testing.assert_allclose(n, axis, rtol=0, atol=tol(4))
    assert abs(phi - angle) < tol(4)


def test_q5_rotation_at_q_i(params):
    # The entries are exactly 0 and +-1; 1e-12 allows for rounding of cos(pi/2).
    expected = [[0, 0, -1], [1, 0, 0], [0, -1, 0]]
    np.testing.assert_allclose(forward_kinematics(params, Q_I)[:3, :3], expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "q, twist",
    [
        (Q_I, (0.35, -0.1, 0.6, 0, -1, 0)),
        (Q_F, (-0.5510, 0.3182, 0.4596, 1.0607, 0, 0.1464)),
    ],
    ids=["q_i", "q_f"],
)
def test_q6_twist(params, q, twist):
    np.testing.assert_allclose(jacobian(params, q) @ QDOT, twist, rtol=0, atol=tol(4))


@pytest.mark.parametrize(
    "q, u1, sigma, w",
    [
        (Q_I, (0.3660, -0.3263, 0.8715), (0.7432, 0.7013, 0.2140), 0.1116),
        (Q_F, (-0.7114, -0.0975, 0.6959), (0.9324, 0.6369, 0.0994), 0.0590),
    ],
    ids=["q_i", "q_f"],
)
def test_q7_manipulability(params, q, u1, sigma, w):
    m = velocity_manipulability(params, q)
    axis = m.axes[:, 0] * np.sign(m.axes[:, 0] @ np.asarray(u1))  # a singular vector's sign is free
    np.testing.assert_allclose(axis, u1, rtol=0, atol=tol(4))
    np.testing.assert_allclose(m.singular_values, sigma, rtol=0, atol=tol(4))
    assert abs(m.w - w) < tol(4)
    # w is the volume measure sigma1 sigma2 sigma3 (the report's 0.5212 / 0.9324 are not).
    assert abs(m.w - np.prod(m.singular_values)) < 1e-12


CASE_1 = ((-0.1, -0.7, 0.3), (-1.57, 0, -1.47, -1.47, -1.47, -1.47))
CASE_2 = ((0.64, -0.10, 1.14), (0, 0.8, 0, 1, 2, 0))


@pytest.mark.parametrize(
    "case, method, error_mm, decimals, iterations, converged",
    [
        (CASE_1, "newton", 0.2823, 4, 1, True),
        (CASE_1, "gradient", 0.9967, 4, 43, True),
        (CASE_2, "newton", 0.1568, 4, 2, True),
        (CASE_2, "gradient", 12.878, 3, 100, False),  # hits the 100-iteration cap
    ],
    ids=["case1-newton", "case1-gradient", "case2-newton", "case2-gradient"],
)
def test_q8_inverse_geometry(params, case, method, error_mm, decimals, iterations, converged):
    x_des, q0 = case
    res = solve_ik_position(params, x_des, q0, method=method, tol=1e-3, max_iter=100, step=1.2)
    assert abs(res.error * 1e3 - error_mm) < tol(decimals)
    assert res.iterations == iterations
    assert res.converged is converged
    # the reported error is the true residual at the returned q
    assert abs(np.linalg.norm(np.asarray(x_des) - forward_kinematics(params, res.q)[:3, 3]) - res.error) < 1e-15


def test_q18_minimum_time(params):
    assert abs(minimum_time(params, Q_DI, Q_DF, MU2) - 0.4102) < tol(4)
    per_joint = minimum_time_per_joint(params, Q_DI, Q_DF, MU2)
    assert abs(per_joint[:3].max() - 0.3432) < tol(4)  # joints 1-3
    assert per_joint[3:].min() > per_joint[:3].max()  # joints 4-6 bind


def test_inertia_diagonal_at_q_di(params):
    diag = np.diag(inertia_matrix(params, Q_DI))
    np.testing.assert_allclose(diag, (8.0389, 8.5266, 1.0100, 0.1190, 0.0690, 0.0590), rtol=0, atol=tol(4))
