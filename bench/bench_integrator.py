"""rk4_step at dt = 0.1 ms, one state per call as the simulator node calls it: simulated time
/ wall time (goal >= 3) and the ratio vs the same RK4 written in Python on pin.aba.

Run: source scripts/env.sh && python bench/bench_integrator.py
"""

import numpy as np
import pinocchio as pin
from timing import per_call

from cea_arm_model import backend, gravity_torque, load_params, rk4_step
from cea_arm_model.pinocchio_model import build_pinocchio_model

DT = 1e-4  # s, the simulator's physics step
STEPS = 2000  # 0.2 s simulated per timed run


def main():
    params = load_params()
    arm = build_pinocchio_model(params)
    fv = np.array(params.viscous_friction)
    q0 = np.array([-1.0, 0.0, -1.0, -1.0, -1.0, -1.0])
    qd0 = np.zeros(6)
    tau = gravity_torque(params, q0) + 20.0  # held torque: the arm moves

    def pin_fd(q, qd):
        return pin.aba(arm.model, arm.data, q, qd, tau - fv * qd)

    def pin_rk4(q, qd):
        k1v = pin_fd(q, qd)
        k2q = qd + 0.5 * DT * k1v
        k2v = pin_fd(q + 0.5 * DT * qd, k2q)
        k3q = qd + 0.5 * DT * k2v
        k3v = pin_fd(q + 0.5 * DT * k2q, k3q)
        k4q = qd + DT * k3v
        k4v = pin_fd(q + DT * k3q, k4q)
        return q + DT / 6.0 * (qd + 2 * k2q + 2 * k3q + k4q), qd + DT / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)

    def run(step):
        q, qd = q0, qd0
        for _ in range(STEPS):
            q, qd = step(q, qd)
        return q, qd

    ours = run(lambda q, qd: rk4_step(params, q, qd, tau, DT))
    ref = run(pin_rk4)
    print(f"backend: {'numba' if backend.kernels() else 'numpy'}; after {STEPS * DT:.1f} s max |q - q_pin| = {np.abs(ours[0] - ref[0]).max():.2e} rad")
    t_ours, _ = per_call(lambda: run(lambda q, qd: rk4_step(params, q, qd, tau, DT)), number=1, repeat=7)
    t_pin, _ = per_call(lambda: run(pin_rk4), number=1, repeat=7)
    print(f"rk4_step: {t_ours / STEPS * 1e6:.2f} us per step, real-time factor {STEPS * DT / t_ours:.1f}  (goal >= 3)")
    print(f"pin.aba RK4 in Python: {t_pin / STEPS * 1e6:.2f} us per step, real-time factor {STEPS * DT / t_pin:.1f}")
    print(f"rk4_step vs pin.aba RK4: ratio {t_ours / t_pin:.2f}x")


if __name__ == "__main__":
    main()
