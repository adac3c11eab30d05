"""Inverse geometry, position only (3 of 6 DOF): the tool origin O_E to X_d in frame 0.

Three iterative methods on ``e = X_d - p_0E(q)`` with the linear Jacobian Jv (3 x 6):

* ``newton``: ``q += pinv(Jv) e`` (Newton-Raphson with the Moore-Penrose pseudo-inverse);
* ``gradient``: ``q += step Jv^T e`` (gradient of ``|e|^2 / 2``, the report's step 1.2);
* ``dls``: damped least squares ``q += Jv^T (Jv Jv^T + damping^2 I)^-1 e``, robust near
  singularities.

They stop when ``|e| < tol`` or after ``max_iter`` updates and return an ``IKResult``
rather than raising when they do not converge.
"""

from __future__ import annotations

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
    reason: '' when converged, else why not."""

    q: np.ndarray
    iterations: int
    error: float
    converged: bool
    reason: str = ""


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
    [m] is the damped-least-squares factor. Joint limits are not enforced here.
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
            return IKResult(q=q, iterations=k, error=err, converged=False, reason="diverged (non-finite error)")
    converged = err < tol
    reason = "" if converged else f"error {err * 1e3:.3f} mm still >= tol {tol * 1e3:.3f} mm after {k} iterations"
    return IKResult(q=q, iterations=k, error=err, converged=converged, reason=reason)
