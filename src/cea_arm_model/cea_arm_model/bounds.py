"""Bounds of the dynamic model over the joint box [q_min, q_max] (report Q14/Q16).

* mu1 = min over q of the smallest eigenvalue of A(q) [kg m^2],
* mu2 = max over q of the largest eigenvalue of A(q) [kg m^2],
* max ||G(q)||_1 [N m].

``grid_bounds`` evaluates them on a regular grid of ``samples_per_joint`` values per
joint (both limits included), in chunks with the batched ``inertia_and_gravity``. A grid
only gives an upper estimate of a minimum and a lower estimate of a maximum (doc/robot.md,
item 2: the report's numbers come from 4 per joint; 7 per joint lowers mu1 to 0.0574 and
raises max ||G||_1 to 134.888), so ``refine_bounds`` runs bounded local optimisation
(L-BFGS-B, central-difference gradients) from the best grid points of each quantity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import joint_array
from .dynamics import inertia_and_gravity
from .params import ArmParams
from .progress import Progress

_CHUNK = 8192  # grid points per batched evaluation
#: Grids with at least this many points show a progress bar when ``progress=None``.
PROGRESS_MIN_POINTS = 100_000
#: Best grid points kept per quantity as starts for ``refine_bounds``.
DEFAULT_KEEP = 6
_FD_STEP = 1e-6  # [rad] central-difference step of the refinement's gradients


@dataclass(frozen=True)
class BoxBounds:
    """Bounds over the joint box and where they are reached.

    mu1, mu2 [kg m^2]; max_gravity_l1 [N m]; q_mu1, q_mu2, q_gravity (6,) [rad] the
    configurations giving them; starts_mu1, starts_mu2, starts_gravity (K, 6) [rad] the
    best distinct grid points of each quantity, best first; n_points evaluated on the
    grid; method: 'grid S^6' or 'grid S^6 + L-BFGS-B'.
    """

    mu1: float
    mu2: float
    max_gravity_l1: float
    q_mu1: np.ndarray
    q_mu2: np.ndarray
    q_gravity: np.ndarray
    starts_mu1: np.ndarray
    starts_mu2: np.ndarray
    starts_gravity: np.ndarray
    n_points: int
    method: str


def _samples(samples_per_joint) -> int:
    if isinstance(samples_per_joint, bool) or int(samples_per_joint) != samples_per_joint or samples_per_joint < 2:
        raise ValueError(f"samples_per_joint: must be an integer >= 2 (both limits are samples), "
                         f"got {samples_per_joint!r}")
    return int(samples_per_joint)


def _axes(params: ArmParams, samples: int) -> np.ndarray:
    """(6, S) grid values per joint, np.linspace(q_min_j, q_max_j, S)."""
    return np.stack([np.linspace(lo, hi, samples) for lo, hi in zip(params.q_min, params.q_max)])


def _grid_chunk(axes: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Grid points start..stop-1 (joint 1 varies slowest), shape (stop - start, 6)."""
    idx = np.unravel_index(np.arange(start, stop), (axes.shape[1],) * axes.shape[0])
    return np.stack([axes[j, idx[j]] for j in range(axes.shape[0])], axis=1)


def joint_grid(params: ArmParams, samples_per_joint: int) -> np.ndarray:
    """All S^6 grid configurations (S^6, 6) [rad], S = samples_per_joint values per joint
    from q_min to q_max inclusive; joint 1 varies slowest."""
    s = _samples(samples_per_joint)
    return _grid_chunk(_axes(params, s), 0, s**6)


class _Best:
    """The ``keep`` smallest values seen so far with their configurations, one per value."""

    def __init__(self, keep: int):
        self.keep = keep
        self.values = np.zeros(0)
        self.q = np.zeros((0, 6))

    def offer(self, values: np.ndarray, q: np.ndarray) -> None:
        vals = np.concatenate([self.values, values])
        qs = np.concatenate([self.q, q])
        order = np.argsort(vals, kind="stable")
        sorted_vals = vals[order]
        # grid copies of one value (q1 and q6 do not change A or G) count once
        new_value = np.r_[True, ~np.isclose(sorted_vals[1:], sorted_vals[:-1], rtol=1e-9, atol=0.0)]
        keep = order[np.flatnonzero(new_value)[: self.keep]]
        self.values, self.q = vals[keep], qs[keep]


def grid_bounds(params: ArmParams, samples_per_joint: int, *, progress: bool | None = None,
                keep: int = DEFAULT_KEEP) -> BoxBounds:
    """mu1, mu2 and max ||G||_1 on the S^6 grid (see ``joint_grid``).

    ``progress``: draw a progress bar on stderr (None: only for grids of at least
    ``PROGRESS_MIN_POINTS`` points). ``keep``: best distinct grid points stored per
    quantity as starts for ``refine_bounds``.
    """
    s = _samples(samples_per_joint)
    if int(keep) != keep or keep < 1:
        raise ValueError(f"keep: must be a positive integer, got {keep!r}")
    axes = _axes(params, s)
    total = s**6
    show = total >= PROGRESS_MIN_POINTS if progress is None else bool(progress)
    bar = Progress(total, f"grid {s}^6") if show else None
    lo, hi, grav = _Best(int(keep)), _Best(int(keep)), _Best(int(keep))
    if bar:
        bar.update(0)
    for start in range(0, total, _CHUNK):
        q = _grid_chunk(axes, start, min(total, start + _CHUNK))
        a, g = inertia_and_gravity(params, q)
        eig = np.linalg.eigvalsh(a)
        lo.offer(eig[:, 0], q)
        hi.offer(-eig[:, -1], q)
        grav.offer(-np.abs(g).sum(axis=1), q)
        if bar:
            bar.update(min(total, start + _CHUNK))
    if bar:
        bar.close()
    return BoxBounds(mu1=float(lo.values[0]), mu2=float(-hi.values[0]), max_gravity_l1=float(-grav.values[0]),
                     q_mu1=lo.q[0].copy(), q_mu2=hi.q[0].copy(), q_gravity=grav.q[0].copy(),
                     starts_mu1=lo.q, starts_mu2=hi.q, starts_gravity=grav.q,
                     n_points=total, method=f"grid {s}^6")


def _objectives(params: ArmParams, q: np.ndarray) -> np.ndarray:
    """(N, 3): lambda_min(A), -lambda_max(A), -||G||_1 at q (N, 6) (all to be minimised)."""
    a, g = inertia_and_gravity(params, q)
    eig = np.linalg.eigvalsh(a)
    return np.stack([eig[:, 0], -eig[:, -1], -np.abs(g).sum(axis=1)], axis=1)


def _value_and_gradient(params: ArmParams, q: np.ndarray, which: int):
    """Objective ``which`` and its central-difference gradient, in one batched call."""
    steps = np.concatenate([np.zeros((1, 6)), _FD_STEP * np.eye(6), -_FD_STEP * np.eye(6)])
    f = _objectives(params, q[None] + steps)[:, which]
    return float(f[0]), (f[1:7] - f[7:]) / (2 * _FD_STEP)


def refine_bounds(params: ArmParams, grid: BoxBounds, *, starts=None, max_iter: int = 200) -> BoxBounds:
    """Improve a grid's bounds by L-BFGS-B inside [q_min, q_max].

    ``starts``: None (every best grid point stored in ``grid``), an int k (the k best
    of each quantity), or explicit start configurations (S, 6) [rad] used for all three.
    Returns a BoxBounds with mu1 <= grid.mu1, mu2 >= grid.mu2, max_gravity_l1 >=
    grid.max_gravity_l1 (the grid values are kept where no start improves them).
    """
    if starts is None or isinstance(starts, (int, np.integer)) and not isinstance(starts, bool):
        k = None if starts is None else int(starts)
        if k is not None and k < 1:
            raise ValueError(f"starts: must be a positive count or (S, 6) configurations, got {starts!r}")
        per_quantity = [grid.starts_mu1[:k], grid.starts_mu2[:k], grid.starts_gravity[:k]]
    else:
        explicit, _ = joint_array(starts, "starts")
        per_quantity = [explicit] * 3
    from scipy.optimize import minimize  # here, not at the top: slow to import, and every node imports this package

    box = list(zip(params.q_min, params.q_max))
    options = {"maxiter": max_iter, "ftol": 1e-14, "gtol": 1e-10}
    best_val = [grid.mu1, -grid.mu2, -grid.max_gravity_l1]
    best_q = [grid.q_mu1, grid.q_mu2, grid.q_gravity]
    for which, starts_q in enumerate(per_quantity):
        for q0 in starts_q:
            q0 = np.clip(q0, params.q_min, params.q_max)
            res = minimize(lambda q, w=which: _value_and_gradient(params, q, w), q0, jac=True,
                           method="L-BFGS-B", bounds=box, options=options)
            q_opt = np.clip(res.x, params.q_min, params.q_max)
            val = float(_objectives(params, q_opt[None])[0, which])
            if val < best_val[which]:
                best_val[which], best_q[which] = val, q_opt
    return BoxBounds(mu1=best_val[0], mu2=-best_val[1], max_gravity_l1=-best_val[2],
                     q_mu1=np.asarray(best_q[0]), q_mu2=np.asarray(best_q[1]), q_gravity=np.asarray(best_q[2]),
                     starts_mu1=grid.starts_mu1, starts_mu2=grid.starts_mu2, starts_gravity=grid.starts_gravity,
                     n_points=grid.n_points, method=grid.method + " + L-BFGS-B")
