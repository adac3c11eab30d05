"""forward_dynamics on ONE state vs pin.aba called from Python on the same state (goal <= 10x).

Run: source scripts/env.sh && python bench/bench_forward_dynamics.py
"""

import numpy as np
import pinocchio as pin
from timing import per_call, report

from cea_arm_model import backend, forward_dynamics, load_params
from cea_arm_model.pinocchio_model import build_pinocchio_model


def main():
    params = load_params()
    arm = build_pinocchio_model(params)
    rng = np.random.default_rng(0)
    q = rng.uniform(params.q_min, params.q_max)
    qd = rng.normal(size=6)
    tau = 100.0 * rng.normal(size=6)
    tau_pin = tau - params.viscous_friction * qd  # friction outside pin's timed call
    ours = forward_dynamics(params, q, qd, tau)
    ref = pin.aba(arm.model, arm.data, q, qd, tau_pin)
    print(f"backend: {'numba' if backend.kernels() else 'numpy'}; max |ours - pin| = {np.abs(ours - ref).max():.2e} rad/s^2")
    t_ours, _ = per_call(lambda: forward_dynamics(params, q, qd, tau), number=20000)
    t_pin, _ = per_call(lambda: pin.aba(arm.model, arm.data, q, qd, tau_pin), number=20000)
    report("forward_dynamics (1 state) vs pin.aba", t_ours, t_pin, "<= 10x")


if __name__ == "__main__":
    main()
