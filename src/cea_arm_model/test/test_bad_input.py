"""Bad input at the library's boundary raises ValueError naming the argument and the problem."""

import numpy as np
import pytest

from cea_arm_model import forward_dynamics, forward_kinematics, inertia_matrix, jacobian, quintic, rk4_step
from cea_arm_model.inverse_kinematics import solve_ik_position

NAN_Q = [0.0, 0.0, np.nan, 0.0, 0.0, 0.0]
BAD_Q = [
    (np.zeros(5), r"q: expected shape \(6,\), got \(5,\)"),
    (np.zeros((4, 5)), r"q: expected shape \(N, 6\), got \(4, 5\)"),
    (np.zeros((2, 2, 6)), r"q: expected shape \(6,\) or \(N, 6\), got \(2, 2, 6\)"),
    (np.zeros(()), r"q: expected shape .* got \(\)"),
    (NAN_Q, r"q: holds NaN or infinite values \(first at index \(2,\)\)"),  # the vector's own index
    (np.where(np.arange(12).reshape(2, 6) == 9, np.nan, 0.0), r"q: holds NaN or infinite values \(first at index \(1, 3\)\)"),
    ([0, 0, 0, np.inf, 0, 0], r"q: holds NaN or infinite"),
    (["a"] * 6, r"q: expected numbers"),
]
IDS = ["length", "columns", "3d", "scalar", "nan", "nan_batch", "inf", "text"]


@pytest.mark.parametrize("fn", [forward_kinematics, jacobian, inertia_matrix], ids=lambda f: f.__name__)
@pytest.mark.parametrize("q, match", BAD_Q, ids=IDS)
def test_joint_functions(params, fn, q, match):
    with pytest.raises(ValueError, match=match):
        fn(params, q)


@pytest.mark.parametrize("q, match", BAD_Q, ids=IDS)
def test_forward_dynamics_bad_q(params, q, match):
    with pytest.raises(ValueError, match=match):
        forward_dynamics(params, q, np.zeros(6), np.zeros(6))


@pytest.mark.parametrize(
    "qdot, tau, match",
    [
        (np.zeros(7), np.zeros(6), r"qdot: expected shape \(6,\), got \(7,\)"),
        (np.zeros(6), np.zeros(3), r"tau: expected shape \(6,\), got \(3,\)"),
        (np.array(NAN_Q), np.zeros(6), r"qdot: holds NaN"),
        (np.zeros(6), np.array(NAN_Q), r"tau: holds NaN"),
        (np.zeros((3, 6)), np.zeros(6), r"qdot: batch of 3 does not match q's batch of 4"),
    ],
    ids=["qdot-length", "tau-length", "qdot-nan", "tau-nan", "batch-mismatch"],
)
def test_forward_dynamics_bad_velocity_or_torque(params, qdot, tau, match):
    q = np.zeros((4, 6)) if qdot.ndim == 2 else np.zeros(6)
    with pytest.raises(ValueError, match=match):
        forward_dynamics(params, q, qdot, tau)


def test_rk4_bad_step(params):
    with pytest.raises(ValueError, match="dt: must be a finite step"):
        rk4_step(params, np.zeros(6), np.zeros(6), np.zeros(6), float("nan"))


X = (-0.1, -0.7, 0.3)
Q0 = (-1.57, 0, -1.47, -1.47, -1.47, -1.47)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(x_des=(0.1, 0.2)), r"x_des: expected shape \(3,\), got \(2,\)"),
        (dict(x_des=(0.1, np.nan, 0.2)), r"x_des: holds NaN or infinite values \(first at index \(1,\)\)"),
        (dict(q0=Q0[:5]), r"q0: expected shape \(6,\), got \(5,\)"),
        (dict(q0=np.zeros((2, 6))), r"q0: expected shape \(6,\), got \(2, 6\)"),
        (dict(q0=NAN_Q), r"q0: holds NaN"),
        (dict(method="levenberg"), r"method: expected one of .*'levenberg'"),
        (dict(tol=-1e-3), r"tol: must be a positive length"),
        (dict(tol=float("nan")), r"tol: must be a positive length"),
        (dict(max_iter=2.5), r"max_iter: must be a non-negative integer"),
    ],
    ids=["x-length", "x-nan", "q0-length", "q0-batch", "q0-nan", "method", "tol-negative", "tol-nan", "max-iter"],
)
def test_solve_ik_position(params, kwargs, match):
    args = dict(x_des=X, q0=Q0) | kwargs
    x, q0 = args.pop("x_des"), args.pop("q0")
    with pytest.raises(ValueError, match=match):
        solve_ik_position(params, x, q0, **args)


@pytest.mark.parametrize(
    "args, match",
    [
        ((np.zeros(5), np.ones(6), 1.0, 0.5), r"q_start: expected shape \(6,\), got \(5,\)"),
        ((np.zeros(6), NAN_Q, 1.0, 0.5), r"q_goal: holds NaN"),
        ((np.zeros(6), np.zeros((2, 6)), 1.0, 0.5), r"q_goal: expected shape \(6,\), got \(2, 6\)"),
        ((np.zeros(6), np.ones(6), 0.0, 0.5), r"t_final: must be a positive finite duration"),
        ((np.zeros(6), np.ones(6), float("nan"), 0.5), r"t_final: must be a positive finite duration"),
        ((np.zeros(6), np.ones(6), 1.0, [0.1, np.nan]), r"t: holds NaN"),
    ],
    ids=["start-length", "goal-nan", "goal-batch", "t-final-zero", "t-final-nan", "t-nan"],
)
def test_quintic(args, match):
    with pytest.raises(ValueError, match=match):
        quintic(*args)
