"""Inverse geometry, position only (3 of 6 DOF): the tool origin O_E to X_d in frame 0.

Three iterative methods on ``e = X_d - p_0E(q)`` with the linear Jacobian Jv (3 x 6):

* ``newton``: ``q += pinv(Jv) e`` (Newton-Raphson with the Moore-Penrose pseudo-inverse);
* ``gradient``: ``q += step Jv^T e`` (gradient of ``|e|^2 / 2``, the report's step 1.2);
* ``dls``: damped least squares ``q += Jv^T (Jv Jv^T + damping^2 I)^-1 e``, robust near
  singularities.

They stop when ``|e| < tol`` or after ``max_iter`` updates and return an ``IKResult``
rather than raising when they do not converge. Joint limits are not enforced, but the
result says when its q lies outside them (``outside_limits``) and when X_d lies outside
the shell of positions O_E can reach at all (``outside_reach``).

The two diagnoses live here, once, for every caller (the Cartesian planner and the
planner node's goal checks use them too): ``workspace_shell`` / ``reach_problem`` and
``limit_margins`` / ``limit_problem``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import backend
from .checks import joint_array, vector3
from .kinematics import _jacobian_from_frames, _link_frames
from .params import ArmParams

METHODS = ("newton", "gradient", "dls")


@dataclass(frozen=True)
class IKResult:
    """q (6,) [rad]; iterations (updates made); error = |X_d - p_0E(q)| [m]; converged;
    reason: '' when converged, else why not; outside_limits: '' when q lies inside
    [q_min, q_max], else which joints are out and by how much (``limit_problem``);
    outside_reach: '' when X_d lies inside the reachable shell, else why not
    (``reach_problem``; a target outside it cannot converge)."""

    q: np.ndarray
    iterations: int
    error: float
    converged: bool
    reason: str = ""
    outside_limits: str = ""
    outside_reach: str = ""

    @property
    def within_limits(self) -> bool:
        """True when every joint of q lies inside its limits."""
        return not self.outside_limits

    @property
    def target_reachable(self) -> bool:
        """True when X_d lies inside the shell O_E can reach (joint limits ignored)."""
        return not self.outside_reach


# ----------------------------------------------------------------------------- limits, reach
def limit_margins(params: ArmParams, q) -> np.ndarray:
    """Distance of each joint to its nearest limit, min(q - q_min, q_max - q) [rad],
    (6,) [batch]; negative where the limit is violated."""
    qa, batched = joint_array(q)
    m = np.minimum(qa - params.q_min, params.q_max - qa)
    return m if batched else m[0]


def limit_problem(params: ArmParams, q) -> str:
    """'' when every joint of q (6,) [rad] lies inside [q_min, q_max], else each joint
    outside, e.g. ``joint 5 = 1.6870 rad above its upper limit 1.5708 (by 0.1162 rad)``."""
    qv = joint_array(q, "q", allow_batch=False)[0][0]
    out = []
    for j in range(qv.shape[0]):
        if qv[j] < params.q_min[j]:
            out.append(f"joint {j + 1} = {qv[j]:.4f} rad below its lower limit {params.q_min[j]:.4f} "
                       f"(by {params.q_min[j] - qv[j]:.4f} rad)")
        elif qv[j] > params.q_max[j]:
            out.append(f"joint {j + 1} = {qv[j]:.4f} rad above its upper limit {params.q_max[j]:.4f} "
                       f"(by {qv[j] - params.q_max[j]:.4f} rad)")
    return "; ".join(out)


@functools.lru_cache(maxsize=8)
def _shell(params: ArmParams) -> tuple[np.ndarray, float, float]:
    centre = _link_frames(params, np.zeros((1, 6)))[0, 1, :3, 3].copy()
    centre.setflags(write=False)
    d3, r4, r_e = float(params.d[2]), float(abs(params.r[3])), float(abs(params.r[6]))
    return centre, abs(d3 - r4 - r_e), d3 + r4 + r_e


def workspace_shell(params: ArmParams) -> tuple[np.ndarray, float, float]:
    """Centre O_2 (3,) [m, frame 0, read-only] and inner/outer radii [m] of the positions
    O_E can reach, joint limits ignored: O_E is d3 from O_2 to O_3, then r4 to the wrist
    centre, then rE to the tool, so ``|d3 - r4 - rE| <= |O_2 O_E| <= d3 + r4 + rE``."""
    return _shell(params)  # ArmParams is frozen and hashed by identity


def reach_problem(params: ArmParams, x, name: str = "target") -> str:
    """'' when the point x (3,) [m, frame 0] lies inside the reachable shell
    (``workspace_shell``), else why not, naming it ``name``."""
    centre, inner, outer = workspace_shell(params)
    dist = float(np.linalg.norm(np.asarray(x, dtype=float) - centre))
    where = f"|{name} - O_2| = {dist:.4f} m"
    if dist > outer:
        return (f"{name} outside the reachable workspace: {where} > reach {outer:.4f} m "
                f"(O_2 = {np.round(centre, 4).tolist()})")
    if dist < inner:
        return f"{name} inside the unreachable inner ball: {where} < {inner:.4f} m"
    return ""


def position_and_jacobian(params: ArmParams, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p_0E (3,) [m] and the linear Jacobian Jv (3, 6) at one configuration q (6,)."""
    fast = backend.kernels()
    if fast is not None and backend.is_state(q):
        pos, jv = np.empty(3), np.empty((3, 6))
        if fast.position_and_jv(fast.pack(params), q, pos, jv):
            return pos, jv
    frames = _link_frames(params, q[None])
    return frames[0, -1, :3, 3], _jacobian_from_frames(frames)[0, :3]


def ik_update(jv: np.ndarray, e: np.ndarray, method: str, step: float, damping: float) -> np.ndarray:
    """The joint increment dq (6,) of one iteration of ``method`` for error e (3,)."""
    if method == "newton":
        return np.linalg.pinv(jv) @ e
    if method == "gradient":
        return step * (jv.T @ e)
    return jv.T @ np.linalg.solve(jv @ jv.T + damping**2 * np.eye(3), e)


def solve_ik_position(
    params: ArmParams,
    x_des,
    q0,
    *,
    method: str = "newton",
    tol: float = 1e-3,
    max_iter: int = 100,
    step: float = 1.2,
    damping: float = 0.05,
) -> IKResult:
    """Find q with |X_d - p_0E(q)| < tol [m], starting from q0 (6,) [rad].

    ``x_des`` (3,) [m] in frame 0; ``step`` is the gradient method's gain; ``damping``
    [m] is the damped-least-squares factor. Joint limits are not enforced here; the
    result's ``outside_limits`` / ``outside_reach`` say when q breaks them and when
    x_des lies outside the reachable shell.
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    x = vector3(x_des, "x_des")
    qa, _ = joint_array(q0, "q0", allow_batch=False)
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol: must be a positive length [m], got {tol!r}")
    if int(max_iter) != max_iter or max_iter < 0:
        raise ValueError(f"max_iter: must be a non-negative integer, got {max_iter!r}")
    q = qa[0].copy()
    outside_reach = reach_problem(params, x, "x_des")
    pos, jv = position_and_jacobian(params, q)
    e = x - pos
    err = float(np.linalg.norm(e))
    k = 0
    while err >= tol and k < max_iter:
        q = q + ik_update(jv, e, method, step, damping)
        k += 1
        pos, jv = position_and_jacobian(params, q)
        e = x - pos
        err = float(np.linalg.norm(e))
        if not np.isfinite(err):
            return IKResult(q=q, iterations=k, error=err, converged=False, reason="diverged (non-finite error)",
                            outside_reach=outside_reach)
    converged = err < tol
    reason = "" if converged else (f"error {err * 1e3:.3f} mm still >= tol {tol * 1e3:.3f} mm after "
                                   f"{k} iteration{'' if k == 1 else 's'}"
                                   + (f" ({outside_reach})" if outside_reach else ""))
    return IKResult(q=q, iterations=k, error=err, converged=converged, reason=reason,
                    outside_limits=limit_problem(params, q), outside_reach=outside_reach)
