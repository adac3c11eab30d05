"""Fixed-step integration of the forward dynamics (torque held over each step).

The integrator is classical fourth-order Runge-Kutta on the state (q, qdot), with the
joint torque held constant over the step (zero-order hold, like a drive that applies
the last command). It is the model's reference integrator: the simulator node and the
gain design both use it, so their results agree to rounding.
"""

from __future__ import annotations

import numpy as np

from . import backend
from .dynamics import forward_dynamics
from .params import ArmParams


def rk4_step(params: ArmParams, q: np.ndarray, qdot: np.ndarray, tau: np.ndarray, dt: float):
    """One RK4 step of length ``dt`` [s] with ``tau`` (6,) [N m] held; returns (q, qdot).

    Shapes (6,) or (N, 6) (a batch of independent arms). One (6,) state of float64
    arrays runs as a single compiled kernel when numba is available.
    """
    if not np.isfinite(dt):
        raise ValueError(f"dt: must be a finite step [s], got {dt!r}")
    fast = backend.kernels()
    if fast is not None and backend.is_state(q) and backend.is_state(qdot) and backend.is_state(tau):
        q_next, qdot_next = np.empty(6), np.empty(6)
        if fast.rk4_one(fast.pack(params), q, qdot, tau, float(dt), q_next, qdot_next):
            return q_next, qdot_next
        # bad input: the path below raises the ValueError that names it
    k1v = forward_dynamics(params, q, qdot, tau)
    k1q = qdot
    k2q = qdot + 0.5 * dt * k1v
    k2v = forward_dynamics(params, q + 0.5 * dt * k1q, k2q, tau)
    k3q = qdot + 0.5 * dt * k2v
    k3v = forward_dynamics(params, q + 0.5 * dt * k2q, k3q, tau)
    k4q = qdot + dt * k3v
    k4v = forward_dynamics(params, q + dt * k3q, k4q, tau)
    q_next = q + dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
    qdot_next = qdot + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q_next, qdot_next
