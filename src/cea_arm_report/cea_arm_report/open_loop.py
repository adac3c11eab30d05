"""The report's Q9-Q11 line, open loop: Newton IK at every sample, then J and grad H taken
along those unconstrained samples and integrated open loop.

``plan_line_open_loop``: q_d,k by Newton IK at every sample from the previous one (Q9,
1 mm tolerance), then ``qdot_k = J#(q_d,k) xdot_d + (I - J# Jv)(q_d,k) (-alpha grad H(q_d,k))``
integrated (trapezoidal rule) from q_start. It reproduces what the report did, which leaves
the joint limits and the line (see ``reproduce``'s Q10-Q11 rows); the planner's method,
evaluated at the current configuration, is ``cea_arm_model.cartesian.plan_cartesian_line``.
The sampling, the joint-limit cost H and the pseudo-inverse are ``cea_arm_model.cartesian``'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cea_arm_model.cartesian import joint_limit_gradient, line_profile, segment_distance
from cea_arm_model.checks import joint_array, positive_number
from cea_arm_model.inverse_kinematics import position_and_jacobian, solve_ik_position
from cea_arm_model.kinematics import tool_position
from cea_arm_model.params import ArmParams


@dataclass(frozen=True)
class OpenLoopLine:
    """The report's Q9-Q11 computation on a line of M samples.

    t (M,) [s]; x_des, xdot_des (M, 3) [m, m/s]; q_ik (M, 6) [rad] Newton IK per sample,
    no limits (Q9/Q10); q (M, 6) [rad] the open-loop integration with null-space avoidance
    of gain alpha [rad^2/s] (Q11); qdot (M, 6) [rad/s] the integrated rates; x (M, 3) [m]
    p_0E(q); path_error (M,) [m] distance of x from the segment; ik_converged: every
    Newton solve met its tolerance.
    """

    t: np.ndarray
    x_des: np.ndarray
    q_ik: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    path_error: np.ndarray
    ik_converged: bool
    xdot_des: np.ndarray
    alpha: float

    @property
    def max_path_error(self) -> float:
        return float(self.path_error.max())


def plan_line_open_loop(
    params: ArmParams,
    x_start,
    x_goal,
    q_start,
    *,
    speed: float = 1.0,
    sample_period: float = 1e-3,
    alpha: float = 1.0,
    ik_tol: float = 1e-3,
) -> OpenLoopLine:
    """The report's Q11 method (open loop, J and grad H along the unconstrained q_d,k).

    ``ik_tol`` [m] is the Newton tolerance of Q8/Q9 (the report's 1 mm). Returns an
    ``OpenLoopLine``; it does not check limits or reachability (it reproduces the report).
    """
    t, x_des, xdot_des, xs, xg = line_profile(x_start, x_goal, speed, sample_period, 0.0)
    q0, _ = joint_array(q_start, "q_start", allow_batch=False)
    alpha = positive_number(alpha, "alpha", allow_zero=True)
    n = t.shape[0]
    q_ik = np.empty((n, 6))
    q = q0[0]
    converged = True
    for k in range(n):
        res = solve_ik_position(params, x_des[k], q, tol=ik_tol)
        converged &= res.converged
        q = res.q
        q_ik[k] = q
    return _integrate_open_loop(params, t, x_des, xdot_des, q_ik, q0[0], alpha, bool(converged))


def open_loop_with_alpha(params: ArmParams, line: OpenLoopLine, alpha: float) -> OpenLoopLine:
    """``line`` integrated again with the null-space gain ``alpha`` [rad^2/s]: the same
    IK samples q_ik (they do not depend on alpha), the same start; equal to
    ``plan_line_open_loop`` with that alpha, without solving the IK again."""
    alpha = positive_number(alpha, "alpha", allow_zero=True)
    return _integrate_open_loop(params, line.t, line.x_des, line.xdot_des, line.q_ik, line.q[0], alpha,
                                line.ik_converged)


def _integrate_open_loop(params, t, x_des, xdot_des, q_ik, q0, alpha, converged) -> OpenLoopLine:
    """The report's qdot_k along q_ik (M, 6) integrated by the trapezoidal rule from q0 (6,)."""
    n = t.shape[0]
    qdot = np.empty((n, 6))
    grad = joint_limit_gradient(params, q_ik)
    for k in range(n):
        _, jv = position_and_jacobian(params, q_ik[k])
        pinv = jv.T @ np.linalg.inv(jv @ jv.T)
        z = -alpha * grad[k]
        qdot[k] = pinv @ xdot_des[k] + z - pinv @ (jv @ z)
    q_int = np.empty((n, 6))
    q_int[0] = q0
    q_int[1:] = q0 + np.cumsum(0.5 * (qdot[1:] + qdot[:-1]) * np.diff(t)[:, None], axis=0)
    x = tool_position(params, q_int)
    return OpenLoopLine(t=t, x_des=x_des, q_ik=q_ik, q=q_int, qdot=qdot, x=x,
                        path_error=segment_distance(x, x_des[0], x_des[-1]), ik_converged=converged,
                        xdot_des=xdot_des, alpha=float(alpha))
