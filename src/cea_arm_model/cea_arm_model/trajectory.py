"""Quintic joint trajectories, the report's minimum time, and a torque check by inverse dynamics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import joint_array
from .dynamics import inverse_dynamics
from .params import ArmParams
from .polynomial import QUINTIC_PEAK_ACCEL, blend


def quintic(q_start, q_goal, t_final: float, t):
    """Rest-to-rest quintic ``q(t) = q_start + r(t/t_final) D``, D = q_goal - q_start,
    r the time scaling ``polynomial.blend``.

    ``t`` scalar or (M,) [s], clamped to [0, t_final]. Returns (q, qdot, qddot), each
    (6,) for a scalar t or (M, 6).
    """
    q0, _ = joint_array(q_start, "q_start", allow_batch=False)
    q1, _ = joint_array(q_goal, "q_goal", allow_batch=False)
    if not (np.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final: must be a positive finite duration [s], got {t_final!r}")
    t_arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(t_arr)):
        raise ValueError("t: holds NaN or infinite values")
    scalar = t_arr.ndim == 0
    s = np.clip(np.atleast_1d(t_arr) / t_final, 0.0, 1.0)[:, None]
    d = (q1 - q0)[0]
    r, dr, ddr = blend(s)
    q, qd, qdd = q0[0] + r * d, dr / t_final * d, ddr / t_final**2 * d
    if scalar:
        return q[0], qd[0], qdd[0]
    return q, qd, qdd


def acceleration_bound(params: ArmParams, mu2: float) -> np.ndarray:
    """k_a = tau_max r_red / mu2 [rad/s^2], (6,): the report's worst-case joint accelerations."""
    if not (np.isfinite(mu2) and mu2 > 0):
        raise ValueError(f"mu2: must be a positive finite inertia bound [kg m^2], got {mu2!r}")
    return params.torque_limit / mu2


def minimum_time_per_joint(params: ArmParams, q_start, q_goal, mu2: float) -> np.ndarray:
    """t_fj = sqrt(10 |D_j| / (sqrt(3) k_aj)) [s], (6,) (the report prints it without the root)."""
    q0, _ = joint_array(q_start, "q_start", allow_batch=False)
    q1, _ = joint_array(q_goal, "q_goal", allow_batch=False)
    d = np.abs(q1[0] - q0[0])
    return np.sqrt(QUINTIC_PEAK_ACCEL * d / acceleration_bound(params, mu2))


def minimum_time(params: ArmParams, q_start, q_goal, mu2: float) -> float:
    """The report's global minimum time t_f = max_j t_fj [s]."""
    return float(np.max(minimum_time_per_joint(params, q_start, q_goal, mu2)))


@dataclass(frozen=True)
class TorqueCheck:
    """Peak |tau| (6,) [N m] of a sampled motion against ``limit`` (6,); ``ok`` if all inside."""

    peak: np.ndarray
    limit: np.ndarray
    ok: bool

    @property
    def ratio(self) -> np.ndarray:
        """peak / limit per joint (<= 1 is feasible)."""
        return self.peak / self.limit


def check_torques(params: ArmParams, q, qdot, qddot, *, friction: bool = True) -> TorqueCheck:
    """Torques a sampled motion needs, by inverse dynamics (plus friction), vs the limits.

    q, qdot, qddot: (M, 6) samples of the motion.
    """
    tau = inverse_dynamics(params, np.atleast_2d(q), np.atleast_2d(qdot), np.atleast_2d(qddot))
    if friction:
        tau = tau + params.viscous_friction * np.atleast_2d(qdot)
    peak = np.max(np.abs(tau), axis=0)
    return TorqueCheck(peak=peak, limit=np.array(params.torque_limit), ok=bool(np.all(peak <= params.torque_limit)))
