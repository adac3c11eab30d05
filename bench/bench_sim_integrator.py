"""Integrator alone: simulated time / wall time of ArmSimulation at the 0.1 ms physics step.

Runs the simulator core (RK4 of the full dynamics, hard-stop checks, saturation) with
torque G(q_di) held, 1 kHz periods of 10 physics steps, no ROS. Goal: sim/wall >= 3.
Usage: .venv/bin/python bench/bench_sim_integrator.py [simulated_seconds]
"""

import sys
import time

import numpy as np

from cea_arm_model import gravity_torque, load_params
from cea_arm_model.simulation import ArmSimulation
from cea_arm_sim.sim_node import ready_positions


def main():
    sim_seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 2.0
    params = load_params()
    sim = ArmSimulation(params, 1e-4, 1000.0, ready_positions(params))
    tau = gravity_torque(params, sim.q)
    for _ in range(20):                      # warm-up (JIT compilation, caches)
        sim.advance(tau)
    periods = int(round(sim_seconds * 1000))
    start = time.perf_counter()
    for _ in range(periods):
        sim.advance(tau)
    wall = time.perf_counter() - start
    simulated = periods * sim.period_ns * 1e-9
    steps = periods * sim.substeps
    print(f"integrator: {steps} RK4 steps of {sim.physics_step * 1e3:g} ms = {simulated:.3f} s simulated "
          f"in {wall:.3f} s wall")
    print(f"integrator: {wall / steps * 1e6:.2f} us per physics step")
    print(f"integrator: sim/wall = {simulated / wall:.2f}  (goal >= 3)  drift {np.abs(sim.q - sim.q_init).max():.2e} rad")


if __name__ == "__main__":
    main()
