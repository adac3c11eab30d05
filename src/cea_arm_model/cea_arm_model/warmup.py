"""Compile and cache the numba kernels once: ``python -m cea_arm_model.warmup``.

numba compiles a kernel on its first call and caches it on disk next to the installed
module; a fresh install makes that cache stale, so the first process after a build
would pay several seconds of compilation. The set-up script runs this module right
after ``colcon build`` so that nodes, tests and the demo start warm.
"""

from __future__ import annotations

import sys
import time

import numpy as np


def warm_up() -> float:
    """Call every dispatched kernel once on small inputs; returns the wall time [s]."""
    from . import backend
    from .cartesian import plan_cartesian_line
    from .control_law import computed_torque_kernel, update_kernel
    from .dynamics import coriolis_torque, forward_dynamics, gravity_torque, inertia_and_gravity, inverse_dynamics
    from .dynamics import inertia_matrix
    from .integrate import rk4_step
    from .inverse_kinematics import solve_ik_position
    from .kinematics import tool_position
    from .params import load_params

    start = time.perf_counter()
    if backend.kernels() is None:
        return 0.0
    p = load_params()
    q = p.q_mid.copy()
    z = np.zeros(6)
    batch = np.tile(q, (4, 1))
    forward_dynamics(p, q, z, z)
    forward_dynamics(p, batch, batch * 0, batch * 0)
    rk4_step(p, q, z, z, 1e-4)
    kernels = backend.kernels()  # the simulator's period kernel
    kernels.rk4_period(kernels.pack(p), q, z, z, 1e-4, 1, p.q_min, p.q_max, np.zeros(6, dtype=bool),
                       np.empty(6), np.empty(6), np.empty((6, 3), dtype=np.int64))
    update_kernel()  # the controller's per-update kernels
    computed_torque_kernel()
    inertia_matrix(p, q)
    gravity_torque(p, q)
    inertia_and_gravity(p, batch)
    inverse_dynamics(p, batch, batch * 0, batch * 0)
    coriolis_torque(p, batch, batch)
    solve_ik_position(p, tool_position(p, q), q)
    plan_cartesian_line(p, tool_position(p, q) + np.array([0.0, 0.0, 0.01]), q)
    return time.perf_counter() - start


def main() -> int:
    took = warm_up()
    print(f"cea_arm_model: numba kernels ready ({took:.1f} s)" if took else "cea_arm_model: numpy backend (no numba)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
