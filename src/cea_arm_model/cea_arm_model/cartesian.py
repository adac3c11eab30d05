"""Straight lines of the tool origin O_E in frame 0 through inverse kinematics (report Q9-Q11).

Sampling (``line_samples``): a line of length L at speed V sampled every T_s gets
``n = max(1, round(L / (V T_s)))`` intervals, samples ``t_k = k T_s`` (k = 0..n) and
``x_k = (1 - k/n) x_start + (k/n) x_goal``: it runs at constant speed from t = 0, ends
exactly at x_goal on the period grid, and its speed L / (n T_s) is within half a sample
of V (the report's line: L = 1.2701 m, 1 m/s, 1 ms -> 1271 samples,
1.000093 m/s). With ``ramp_time`` T_r > 0 the speed follows quintic blends
``V r(t / T_r)``, ``r(s) = 10 s^3 - 15 s^4 + 6 s^5``, from rest up to V, a cruise, and
back to rest, so position, velocity and acceleration are continuous (C2) and start and
end at rest; the duration ``L / V + T_r`` is rounded to the period grid the same way.

Joint-limit cost (report Q11): ``H(q) = sum_j ((q_j - qbar_j) / (q_max_j - q_min_j))^2``,
the secondary task ``qdot_0 = -alpha grad H(q)`` projected into the null space of the
linear Jacobian Jv (3 x 6), with the pseudo-inverse ``J# = Jv^T (Jv Jv^T)^-1``. (The
report's own open-loop method, J and grad H along the unconstrained IK samples, is
``cea_arm_report.open_loop``.)

* ``plan_cartesian_line`` evaluates everything at the CURRENT configuration q_k:
  ``qdot_k = J#(q_k) (xdot_d,k + K e_k) + (I - J# Jv)(q_k) (-alpha grad H(q_k))``,
  ``e_k = x_d,k - p_0E(q_k)``, ``q_k+1 = q_k + T_s qdot_k``, then refines q_k+1 with
  minimum-norm Newton corrections ``dq = J# e`` (they lie in the row space of Jv, so
  they keep the null-space motion) until ``|e| < refine_tol``.

With a ramp the null-space task is scaled by the current speed over the cruise speed,
so the arm is at rest (qdot = 0) at both ends.

Default ``alpha`` (``DEFAULT_ALPHA = 10`` [rad^2/s]), from a sweep on the report's line
(``python bench/bench_cartesian_line.py --sweep``; its figures in doc/measurements.md): from
alpha = 2 every joint stays inside its limits; 10 keeps a wide margin after the start for a
small rise in peak joint speed, which grows fast beyond 20.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import backend, line_kernel
from .checks import joint_array, positive_number, vector3
from .inverse_kinematics import (  # limit_margins, workspace_shell: also importable from here
    limit_margins,
    limit_problem,
    position_and_jacobian,
    reach_problem,
    workspace_shell,
)
from .kinematics import tool_position
from .params import ArmParams
from .polynomial import blend, blend_integral

#: Null-space gain of the joint-limit avoidance [rad^2/s] (see the module docstring).
DEFAULT_ALPHA = 10.0
#: Task-space feedback of the closed loop, K T_s (0.5: an error halves every sample).
DEFAULT_FEEDBACK_PER_SAMPLE = 0.5
#: Refinement corrections per sample before the planner gives up.
DEFAULT_MAX_REFINE_ITER = 20


# ----------------------------------------------------------------------------- sampling
def _time_scaling(length: float, speed: float, sample_period: float, ramp_time: float):
    """Arc length s(t_k) [m] and its rate [m/s] on t_k = k T_s, ending at s = length."""
    if length == 0.0:
        return np.zeros(1), np.zeros(1), np.zeros(1)
    if ramp_time == 0.0:
        n = max(1, int(round(length / (speed * sample_period))))
        k = np.arange(n + 1)
        t = k * sample_period
        return t, length * k / n, np.full(n + 1, length / (n * sample_period))
    nominal = ramp_time + max(length / speed, ramp_time)
    n = max(2, int(round(nominal / sample_period)))
    total = n * sample_period
    ramp = min(ramp_time, total / 2.0)
    cruise_speed = length / (total - ramp)  # distance = v ramp/2 (up) + v (T - 2 ramp) + v ramp/2 (down)
    t = np.arange(n + 1) * sample_period
    up = np.clip(t / ramp, 0.0, 1.0)
    down = np.clip((total - t) / ramp, 0.0, 1.0)
    # speed V r(u) on the ramps; distance covered V ramp R(u), R the integral of r
    r_up, big_up = blend(up)[0], blend_integral(up)
    r_down, big_down = blend(down)[0], blend_integral(down)
    s = np.where(
        t <= ramp,
        cruise_speed * ramp * big_up,
        np.where(t >= total - ramp, length - cruise_speed * ramp * big_down, cruise_speed * (t - ramp / 2.0)),
    )
    sdot = cruise_speed * np.minimum(r_up, r_down)
    s[-1] = length
    return t, s, sdot


def line_profile(x_start, x_goal, speed, sample_period, ramp_time):
    """Validated (t (M,), x (M, 3), xdot (M, 3), x_start, x_goal) of a straight line (the
    samples of ``line_samples`` and their rates [m/s])."""
    xs = vector3(x_start, "x_start")
    xg = vector3(x_goal, "x_goal")
    speed = positive_number(speed, "speed")
    sample_period = positive_number(sample_period, "sample_period")
    ramp_time = positive_number(ramp_time, "ramp_time", allow_zero=True)
    length = float(np.linalg.norm(xg - xs))
    t, s, sdot = _time_scaling(length, speed, sample_period, ramp_time)
    if length == 0.0:
        return t, xs[None].copy(), np.zeros((1, 3)), xs, xg
    p = (s / length)[:, None]
    x = (1.0 - p) * xs + p * xg
    xdot = sdot[:, None] * ((xg - xs) / length)
    return t, x, xdot, xs, xg


def line_samples(x_start, x_goal, speed: float = 1.0, sample_period: float = 1e-3, ramp_time: float = 0.0):
    """Samples of the straight line from x_start to x_goal (3,) [m, frame 0].

    Returns ``t`` (M,) [s] on the grid k * sample_period and ``x`` (M, 3) [m], with
    ``x[0] = x_start`` and ``x[-1] = x_goal`` exactly (see the module docstring for the
    rule). ``ramp_time`` [s] > 0 accelerates from rest and decelerates to rest with
    quintic blends. Raises ValueError on NaN, wrong shapes or a non-positive speed/period.
    """
    t, x, _, _, _ = line_profile(x_start, x_goal, speed, sample_period, ramp_time)
    return t, x


def segment_distance(x, x_start, x_goal) -> np.ndarray:
    """Distance [m] of points x (M, 3) from the segment [x_start, x_goal], shape (M,)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    xs, xg = np.asarray(x_start, dtype=float), np.asarray(x_goal, dtype=float)
    seg = xg - xs
    length2 = float(seg @ seg)
    if length2 == 0.0:
        return np.linalg.norm(x - xs, axis=1)
    s = np.clip((x - xs) @ seg / length2, 0.0, 1.0)
    return np.linalg.norm(x - (xs + s[:, None] * seg), axis=1)


# ----------------------------------------------------------------------------- cost, reach
def joint_limit_gradient(params: ArmParams, q) -> np.ndarray:
    """grad H(q) = 2 (q - qbar) / (q_max - q_min)^2 [1/rad], (6,) [batch]."""
    qa, batched = joint_array(q)
    g = 2.0 * (qa - params.q_mid) / (params.q_max - params.q_min) ** 2
    return g if batched else g[0]


def reachability_problem(params: ArmParams, x_start, x_goal) -> str:
    """'' when the whole segment lies inside the reachable shell (``workspace_shell``),
    else why not: the goal outside it (``reach_problem``, the IK results' diagnosis), or
    the segment through its inner ball."""
    problem = reach_problem(params, x_goal, "x_goal")
    if problem:
        return problem
    centre, inner, _ = workspace_shell(params)
    xs, xg = np.asarray(x_start, dtype=float), np.asarray(x_goal, dtype=float)
    nearest = float(segment_distance(centre[None], xs, xg)[0])
    if nearest < inner:
        return (f"line passes {nearest:.4f} m from O_2, inside the unreachable inner ball "
                f"of radius {inner:.4f} m")
    return ""


# ----------------------------------------------------------------------------- closed loop
@dataclass(frozen=True)
class CartesianPlan:
    """A straight-line plan of M samples (arrays empty when planning stopped before sample 0).

    t (M,) [s]; q, qdot, qddot (M, 6) [rad, rad/s, rad/s^2]: qdot the closed-loop rate at
    q_k (what the integration used), qddot central differences of qdot; x_des (M, 3) [m]
    the line samples; x (M, 3) [m] achieved p_0E(q_k); path_error (M,) [m] distance of x
    from the segment; max_path_error [m]; limit_margin [rad] smallest distance of any
    joint to a limit over the path (negative = violated; NaN when nothing was planned);
    ok; reason ('' when ok); refine_iterations: Newton corrections used in total.
    On failure the arrays hold the samples planned up to the failure.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    x_des: np.ndarray
    x: np.ndarray
    path_error: np.ndarray
    max_path_error: float
    limit_margin: float
    ok: bool
    reason: str
    refine_iterations: int = 0

    @property
    def duration(self) -> float:
        """t[-1] [s] (0 for an empty plan)."""
        return float(self.t[-1]) if self.t.size else 0.0


def _closed_loop_numpy(params, x_des, xdot_des, null_weight, q_start, sample_period, alpha, feedback_gain,
                       refine_tol, max_refine_iter, q_out, qdot_out, x_out):
    """numpy version of ``line_kernel.closed_loop_line`` (same arguments, same results)."""
    n = x_des.shape[0]
    q = q_start.copy()
    q_mid, q_range2 = params.q_mid, (params.q_max - params.q_min) ** 2
    pos, jv = position_and_jacobian(params, q)
    total = 0
    for k in range(n):
        it = 0
        while True:
            e = x_des[k] - pos
            err = float(np.sqrt(e @ e))
            if not np.isfinite(err):
                return line_kernel.NOT_FINITE, k, total
            if err < refine_tol:
                break
            if it >= max_refine_iter:
                return line_kernel.NOT_CONVERGED, k, total
            m = jv @ jv.T
            if not np.linalg.det(m) > line_kernel.SINGULAR_DET:
                return line_kernel.SINGULAR, k, total
            q = q + jv.T @ np.linalg.solve(m, e)
            pos, jv = position_and_jacobian(params, q)
            it += 1
        total += it
        m = jv @ jv.T
        if not np.linalg.det(m) > line_kernel.SINGULAR_DET:
            return line_kernel.SINGULAR, k, total
        z = -alpha * null_weight[k] * 2.0 * (q - q_mid) / q_range2
        y = np.linalg.solve(m, np.stack([xdot_des[k] + feedback_gain * e, jv @ z], axis=1))
        q_out[k] = q
        qdot_out[k] = jv.T @ y[:, 0] + z - jv.T @ y[:, 1]
        x_out[k] = pos
        if k + 1 < n:
            q = q + sample_period * qdot_out[k]
            pos, jv = position_and_jacobian(params, q)
    return line_kernel.DONE, n, total


def _empty_plan(reason: str) -> CartesianPlan:
    z6, z3, z = np.zeros((0, 6)), np.zeros((0, 3)), np.zeros(0)
    return CartesianPlan(t=z, q=z6, qdot=z6, qddot=z6, x_des=z3, x=z3, path_error=z,
                         max_path_error=float("nan"), limit_margin=float("nan"), ok=False, reason=reason)


def plan_cartesian_line(
    params: ArmParams,
    x_goal,
    q_start,
    *,
    speed: float = 1.0,
    sample_period: float = 1e-3,
    alpha: float = DEFAULT_ALPHA,
    ramp_time: float = 0.0,
    refine_tol: float = 1e-4,
    max_refine_iter: int = DEFAULT_MAX_REFINE_ITER,
    feedback_gain: float | None = None,
    use_numba: bool | None = None,
) -> CartesianPlan:
    """Straight line of O_E from p_0E(q_start) to x_goal (3,) [m, frame 0] by closed-loop IK.

    speed [m/s], sample_period [s], ramp_time [s] as in ``line_samples``; alpha
    [rad^2/s] the null-space joint-limit gain; refine_tol [m] the per-sample tolerance
    of the refinement, at most max_refine_iter corrections per sample; feedback_gain K
    [1/s] (default 0.5 / sample_period; K T_s must be in [0, 2)); use_numba: None =
    the compiled kernel when numba is available.

    Never raises for a goal it cannot reach: returns ``ok=False`` with the reason
    (outside the workspace shell, refinement not converging, a singular Jacobian, a
    joint leaving its limits). Raises ValueError for malformed input.
    """
    q0, _ = joint_array(q_start, "q_start", allow_batch=False)
    q0 = q0[0]
    x_start = tool_position(params, q0)
    t, x_des, xdot_des, xs, xg = line_profile(x_start, x_goal, speed, sample_period, ramp_time)
    sample_period = float(sample_period)
    alpha = positive_number(alpha, "alpha", allow_zero=True)
    refine_tol = positive_number(refine_tol, "refine_tol")
    if int(max_refine_iter) != max_refine_iter or max_refine_iter < 0:
        raise ValueError(f"max_refine_iter: must be a non-negative integer, got {max_refine_iter!r}")
    max_refine_iter = int(max_refine_iter)
    if feedback_gain is None:
        feedback_gain = DEFAULT_FEEDBACK_PER_SAMPLE / sample_period
    feedback_gain = positive_number(feedback_gain, "feedback_gain", allow_zero=True)
    if feedback_gain * sample_period >= 2.0:
        raise ValueError(f"feedback_gain: K * sample_period must be < 2 for a stable loop, "
                         f"got {feedback_gain * sample_period:.3g}")

    outside = limit_problem(params, q0)
    if outside:
        return _empty_plan(f"q_start outside the joint limits: {outside}")
    problem = reachability_problem(params, xs, xg)
    if problem:
        return _empty_plan(problem)

    n = t.shape[0]
    speed_now = np.linalg.norm(xdot_des, axis=1)
    null_weight = speed_now / speed_now.max() if speed_now.max() > 0 else np.zeros(n)
    q_out, qdot_out, x_out = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 3))
    kernel = line_kernel.kernel() if use_numba is None or use_numba else None
    if use_numba and kernel is None:
        raise ValueError("use_numba: numba is not available (or CEA_ARM_MODEL_NUMBA=0)")
    if kernel is not None:
        status, filled, refine_total = kernel(
            backend.kernels().pack(params), np.asarray(params.q_mid), np.asarray(params.q_max - params.q_min),
            x_des, xdot_des, null_weight, q0, sample_period, alpha, feedback_gain, refine_tol, max_refine_iter,
            q_out, qdot_out, x_out)
    else:
        status, filled, refine_total = _closed_loop_numpy(
            params, x_des, xdot_des, null_weight, q0, sample_period, alpha, feedback_gain, refine_tol,
            max_refine_iter, q_out, qdot_out, x_out)

    x_fail = x_des[min(filled, n - 1)]
    t, x_des = t[:filled], x_des[:filled]
    q, qdot, x = q_out[:filled], qdot_out[:filled], x_out[:filled]
    qddot = np.gradient(qdot, sample_period, axis=0) if filled > 1 else np.zeros_like(qdot)
    path_error = segment_distance(x, xs, xg) if filled else np.zeros(0)
    margins = limit_margins(params, q) if filled else np.zeros((0, 6))
    limit_margin = float(margins.min()) if filled else float("nan")
    reason = ""
    if status != line_kernel.DONE:
        at = f"sample {filled} (t = {filled * sample_period:.4f} s, x_des = {np.round(x_fail, 4).tolist()})"
        reason = {
            line_kernel.NOT_CONVERGED: f"IK refinement did not converge to {refine_tol * 1e3:.3g} mm "
                                       f"in {max_refine_iter} iterations at {at}",
            line_kernel.SINGULAR: f"Jacobian singular (det(Jv Jv^T) <= {line_kernel.SINGULAR_DET:g}) at {at}",
            line_kernel.NOT_FINITE: f"non-finite configuration at {at}",
        }[status]
    elif limit_margin < 0:
        k, j = np.unravel_index(int(np.argmin(margins)), margins.shape)
        first = int(np.argmax(margins[:, j] < 0))
        side = "lower" if q[k, j] < params.q_mid[j] else "upper"
        reason = (f"joint {j + 1} leaves its {side} limit at t = {t[first]:.4f} s "
                  f"(by up to {-limit_margin:.4f} rad; raise alpha)")
    return CartesianPlan(t=t, q=q, qdot=qdot, qddot=qddot, x_des=x_des, x=x, path_error=path_error,
                         max_path_error=float(path_error.max()) if filled else float("nan"),
                         limit_margin=limit_margin, ok=not reason, reason=reason,
                         refine_iterations=int(refine_total))

