"""``bag resimulate``'s speed on the sample bag, against the simulator core's own in the same run.

Times ``cea_arm_bag.resimulate.resimulate`` on ``bags/sample_demo.mcap`` (reading the bag, the
re-simulation and the comparison) and, as the reference, ``ArmSimulation.advance`` alone over
the same periods with the same torques (no bag); median of ``--repeats``. Prints simulated
seconds per wall second of each and the ratio.

    source scripts/env.sh && python bench/bench_resimulate.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from cea_arm_bag.reader import BagReader
from cea_arm_bag.resimulate import resimulate
from cea_arm_bag.run_data import load_run
from cea_arm_model import load_params
from cea_arm_model.simulation import ArmSimulation
from timing import load_line

SAMPLE = Path(__file__).resolve().parents[1] / "bags" / "sample_demo.mcap"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    arm = load_params()
    with BagReader(SAMPLE) as bag:
        states = load_run(bag, arm.joint_names)["joint_states"]
    tau = states.effort
    whole, core = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        result = resimulate(SAMPLE)
        whole.append(time.perf_counter() - t0)
        sim = ArmSimulation(arm, result.record["physics_step"], result.record["publish_rate"],
                            states.position[0], states.velocity[0], np.maximum(arm.torque_limit, np.abs(tau).max(axis=0)))
        t0 = time.perf_counter()
        for k in range(1, result.periods + 1):
            sim.advance(tau[k])
        core.append(time.perf_counter() - t0)
    simulated = result.simulated
    w, c = float(np.median(whole)), float(np.median(core))
    print(f"sample bag: {result.periods} periods, {simulated:.3f} s simulated, identical: {result.identical}")
    print(f"bag resimulate (read, re-simulate, compare): {w:.3f} s, {simulated / w:.1f}x real time")
    print(f"simulator core alone (ArmSimulation.advance): {c:.3f} s, {simulated / c:.1f}x real time")
    print(f"resimulate / core speed: {c / w:.2f}")
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
