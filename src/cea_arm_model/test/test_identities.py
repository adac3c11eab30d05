"""Identities the model must satisfy on random states (seeded); tolerances in comments."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cea_arm_model import (
    axis_angle_to_rotation,
    com_jacobians,
    coriolis_torque,
    euler_zxz_to_rotation,
    forward_dynamics,
    forward_kinematics,
    friction_torque,
    gravity_torque,
    inertia_and_gravity,
    inertia_matrix,
    inverse_dynamics,
    jacobian,
    link_frames,
    rk4_step,
    rotation_to_axis_angle,
    rotation_to_euler_zxz,
    tool_position,
)

N = 64


def test_inertia_symmetric_positive_definite(params, rng, random_states):
    q, _, _ = random_states(params, rng, 200)
    a = inertia_matrix(params, q)
    np.testing.assert_allclose(a, np.swapaxes(a, 1, 2), rtol=0, atol=1e-13)  # exact symmetry up to rounding
    assert np.linalg.eigvalsh(a).min() > 0.05  # the grid's mu1 is 0.057


def test_forward_dynamics_inverts_inverse_dynamics(params, rng, random_states):
    q, qd, _ = random_states(params, rng, N)
    qdd = 10.0 * rng.normal(size=(N, 6))
    tau = inverse_dynamics(params, q, qd, qdd) + friction_torque(params, qd)
    # cond(A) <= ~200: 1e-9 relative to the largest acceleration is ample
    np.testing.assert_allclose(forward_dynamics(params, q, qd, tau), qdd, rtol=0, atol=1e-9 * np.abs(qdd).max())


def test_inverse_dynamics_is_a_qdd_plus_c_plus_g(params, rng, random_states):
    q, qd, _ = random_states(params, rng, N)
    qdd = rng.normal(size=(N, 6))
    a, g = inertia_and_gravity(params, q)  # Jacobian formulas, independent of RNEA
    expected = np.einsum("nij,nj->ni", a, qdd) + coriolis_torque(params, q, qd) + g
    np.testing.assert_allclose(inverse_dynamics(params, q, qd, qdd), expected, rtol=0, atol=1e-10)  # N m


def test_gravity_is_inverse_dynamics_at_rest(params, rng, random_states):
    q, _, _ = random_states(params, rng, N)
    zero = np.zeros_like(q)
    np.testing.assert_allclose(gravity_torque(params, q), inverse_dynamics(params, q, zero, zero), rtol=0, atol=1e-10)


def test_coriolis_is_inverse_dynamics_without_gravity(params, rng, random_states):
    q, qd, _ = random_states(params, rng, N)
    c = coriolis_torque(params, q, qd)
    np.testing.assert_allclose(c, inverse_dynamics(params, q, qd, np.zeros_like(q), gravity=False), rtol=0, atol=1e-12)
    np.testing.assert_allclose(coriolis_torque(params, q, 2 * qd), 4 * c, rtol=0, atol=1e-10)  # quadratic in qdot
    # passivity: qdot^T C(q, qdot) = qdot^T (A_dot/2) qdot, A_dot by central differences along qdot
    h = 1e-6
    a_dot = (inertia_matrix(params, q + h * qd) - inertia_matrix(params, q - h * qd)) / (2 * h)
    lhs = np.einsum("ni,ni->n", qd, c)
    rhs = 0.5 * np.einsum("ni,nij,nj->n", qd, a_dot, qd)
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-6)  # finite-difference error O(h^2) ~ 1e-9, rounding ~1e-9


def _vee(w):
    return np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / 2.0


def test_jacobian_matches_finite_differences(params, rng):
    h = 1e-6  # central differences: truncation ~h^2 = 1e-12, rounding ~1e-16/h = 1e-10
    for q in rng.uniform(params.q_min, params.q_max, size=(10, 6)):
        j = jacobian(params, q)
        fd = np.empty((6, 6))
        for k in range(6):
            dq = np.zeros(6)
            dq[k] = h
            gp, gm = forward_kinematics(params, q + dq), forward_kinematics(params, q - dq)
            fd[:3, k] = (gp[:3, 3] - gm[:3, 3]) / (2 * h)
            r_dot = (gp[:3, :3] - gm[:3, :3]) / (2 * h)
            fd[3:, k] = _vee(r_dot @ forward_kinematics(params, q)[:3, :3].T)
        np.testing.assert_allclose(j, fd, rtol=0, atol=1e-8)


def test_com_jacobians_match_finite_differences(params, rng):
    h = 1e-6
    q = rng.uniform(params.q_min, params.q_max)
    jv, _ = com_jacobians(params, q)

    def com(qq):
        f = link_frames(params, qq)[:6]
        return f[:, :3, 3] + np.einsum("bij,bj->bi", f[:, :3, :3], params.com)

    for k in range(6):
        dq = np.zeros(6)
        dq[k] = h
        np.testing.assert_allclose(jv[:, :, k], (com(q + dq) - com(q - dq)) / (2 * h), rtol=0, atol=1e-8)


def test_axis_angle_round_trip(rng):
    axes = rng.normal(size=(50, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = rng.uniform(1e-6, np.pi - 1e-6, 50)
    n, phi = rotation_to_axis_angle(axis_angle_to_rotation(axes, angles))
    np.testing.assert_allclose(phi, angles, rtol=0, atol=1e-9)  # near pi the axis conditioning is ~1/sin(phi)
    np.testing.assert_allclose(n, axes, rtol=0, atol=1e-9)


def test_axis_angle_zero_and_pi(rng):
    n, phi = rotation_to_axis_angle(np.eye(3))
    assert phi == 0.0 and abs(np.linalg.norm(n) - 1) < 1e-15
    for axis in list(np.eye(3)) + list(rng.normal(size=(10, 3))):
        axis = axis / np.linalg.norm(axis)
        rot = axis_angle_to_rotation(axis, np.pi)
        n, phi = rotation_to_axis_angle(rot)
        assert abs(phi - np.pi) < 1e-12
        assert abs(abs(n @ axis) - 1.0) < 1e-12  # +-axis: both describe the same half turn
        np.testing.assert_allclose(axis_angle_to_rotation(n, phi), rot, rtol=0, atol=1e-12)


def test_euler_zxz_round_trip(rng):
    angles = np.column_stack([rng.uniform(-np.pi, np.pi, 50), rng.uniform(1e-3, np.pi - 1e-3, 50), rng.uniform(-np.pi, np.pi, 50)])
    rot = euler_zxz_to_rotation(angles)
    np.testing.assert_allclose(rotation_to_euler_zxz(rot), angles, rtol=0, atol=1e-10)
    np.testing.assert_allclose(euler_zxz_to_rotation(rotation_to_euler_zxz(rot)), rot, rtol=0, atol=1e-12)


@pytest.mark.parametrize("theta", [0.0, np.pi])
def test_euler_zxz_gimbal_lock(rng, theta):
    for psi, phi in rng.uniform(-np.pi, np.pi, size=(10, 2)):
        rot = euler_zxz_to_rotation([psi, theta, phi])
        out = rotation_to_euler_zxz(rot)
        assert out[0] == 0.0 and abs(out[1] - theta) < 1e-12  # convention: psi = 0 carries nothing
        np.testing.assert_allclose(euler_zxz_to_rotation(out), rot, rtol=0, atol=1e-12)


def test_batch_equals_loop(params, rng, random_states):
    q, qd, tau = random_states(params, rng, 7)
    qdd = rng.normal(size=(7, 6))
    per_q = {
        "link_frames": lambda x: link_frames(params, x),
        "forward_kinematics": lambda x: forward_kinematics(params, x),
        "tool_position": lambda x: tool_position(params, x),
        "jacobian": lambda x: jacobian(params, x),
        "com_jacobians": lambda x: np.stack(com_jacobians(params, x)),
        "inertia_matrix": lambda x: inertia_matrix(params, x),
        "gravity_torque": lambda x: gravity_torque(params, x),
    }
    for name, f in per_q.items():
        batch = f(q)
        if name == "com_jacobians":
            batch = np.swapaxes(batch, 0, 1)
        np.testing.assert_allclose(batch, np.stack([f(x) for x in q]), rtol=0, atol=1e-13, err_msg=name)
    a, g = inertia_and_gravity(params, q)
    for i in range(7):
        ai, gi = inertia_and_gravity(params, q[i])
        np.testing.assert_allclose(a[i], ai, rtol=0, atol=1e-13)
        np.testing.assert_allclose(g[i], gi, rtol=0, atol=1e-12)
    cases = {
        "inverse_dynamics": (lambda *s: inverse_dynamics(params, *s), (q, qd, qdd)),
        "coriolis_torque": (lambda *s: coriolis_torque(params, *s), (q, qd)),
        "friction_torque": (lambda *s: friction_torque(params, *s), (qd,)),
        "forward_dynamics": (lambda *s: forward_dynamics(params, *s), (q, qd, tau)),
    }
    for name, (f, args) in cases.items():
        loop = np.stack([f(*(x[i] for x in args)) for i in range(7)])
        np.testing.assert_allclose(f(*args), loop, rtol=0, atol=1e-12 * max(1.0, np.abs(loop).max()), err_msg=name)
    qn, qdn = rk4_step(params, q, qd, tau, 1e-3)
    for i in range(7):
        qi, qdi = rk4_step(params, q[i], qd[i], tau[i], 1e-3)
        np.testing.assert_allclose(qn[i], qi, rtol=0, atol=1e-13)
        np.testing.assert_allclose(qdn[i], qdi, rtol=0, atol=1e-11)
    rot = forward_kinematics(params, q)[:, :3, :3]
    n, phi = rotation_to_axis_angle(rot)
    eul = rotation_to_euler_zxz(rot)
    for i in range(7):
        ni, phii = rotation_to_axis_angle(rot[i])
        np.testing.assert_allclose(n[i], ni, atol=1e-15)
        assert abs(phi[i] - phii) < 1e-15
        np.testing.assert_allclose(eul[i], rotation_to_euler_zxz(rot[i]), atol=1e-15)
        np.testing.assert_allclose(axis_angle_to_rotation(n, phi)[i], axis_angle_to_rotation(n[i], phi[i]), atol=1e-15)
        np.testing.assert_allclose(euler_zxz_to_rotation(eul)[i], euler_zxz_to_rotation(eul[i]), atol=1e-15)


def _simulate(params, q0, qd0, tau, dt, t_end):
    q, qd = q0, qd0
    for _ in range(int(round(t_end / dt))):
        q, qd = rk4_step(params, q, qd, tau, dt)
    return np.concatenate([q, qd])


def test_rk4_fourth_order_and_matches_solve_ivp(params):
    q0 = np.array([-1.0, 0.2, -1.0, -0.5, 0.3, -0.5])
    qd0 = np.array([0.5, -0.5, 0.5, 1.0, -1.0, 1.0])
    tau = gravity_torque(params, q0) + np.array([50.0, -50.0, 20.0, 5.0, -5.0, 5.0])
    t_end = 0.05

    def rhs(_, x):
        return np.concatenate([x[6:], forward_dynamics(params, x[:6], x[6:], tau)])

    ref = solve_ivp(rhs, (0, t_end), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    errors = [np.abs(_simulate(params, q0, qd0, tau, dt, t_end) - ref).max() for dt in (2e-3, 1e-3, 5e-4)]
    ratios = errors[0] / errors[1], errors[1] / errors[2]
    # 4th order: halving dt divides the error by 2^4 = 16 (asymptotically); allow 12..20
    assert all(12 < r < 20 for r in ratios), (errors, ratios)
    # the simulator's step, 0.1 ms, agrees with the tight reference to 1e-9
    assert np.abs(_simulate(params, q0, qd0, tau, 1e-4, t_end) - ref).max() < 1e-9
