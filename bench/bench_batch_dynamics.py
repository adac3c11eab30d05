"""Batched inertia_and_gravity over the 7^6 = 117,649 grid of [q_min, q_max] vs a Python loop
of pin.crba + pin.computeGeneralizedGravity over the same grid (goal <= 1x).

Run: source scripts/env.sh && python bench/bench_batch_dynamics.py
"""

import time

import numpy as np
import pinocchio as pin

from cea_arm_model import backend, inertia_and_gravity, inertia_matrix, gravity_torque, load_params
from cea_arm_model.pinocchio_model import build_pinocchio_model

SAMPLES = 7


def grid(params, k):
    axes = [np.linspace(lo, hi, k) for lo, hi in zip(params.q_min, params.q_max)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 6)


def pin_loop(arm, qs):
    a = np.empty((qs.shape[0], 6, 6))
    g = np.empty((qs.shape[0], 6))
    for n, q in enumerate(qs):
        a[n] = pin.crba(arm.model, arm.data, q)
        g[n] = pin.computeGeneralizedGravity(arm.model, arm.data, q)
    return a, g


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def main():
    params = load_params()
    arm = build_pinocchio_model(params)
    qs = grid(params, SAMPLES)
    inertia_and_gravity(params, qs[:10])  # JIT compile / cache load outside the timing
    t_ours, (a, g) = best_of(lambda: inertia_and_gravity(params, qs), 5)
    t_two, _ = best_of(lambda: (inertia_matrix(params, qs), gravity_torque(params, qs)), 3)
    t_pin, (a_pin, g_pin) = best_of(lambda: pin_loop(arm, qs), 3)
    a_pin = np.triu(a_pin) + np.swapaxes(np.triu(a_pin, 1), 1, 2)
    print(f"backend: {'numba' if backend.kernels() else 'numpy'}; {qs.shape[0]} configurations")
    print(f"max |A - A_pin| = {np.abs(a - a_pin).max():.2e} kg m^2, max |G - G_pin| = {np.abs(g - g_pin).max():.2e} N m")
    print(f"mu1 = {np.linalg.eigvalsh(a).min():.4f}, mu2 = {np.linalg.eigvalsh(a).max():.4f} kg m^2 (reference 0.0574, 10.1986)")
    print(f"inertia_and_gravity (grid): ours {t_ours:.3f} s, pin loop {t_pin:.3f} s, ratio {t_ours / t_pin:.3f}x  (goal <= 1x)")
    print(f"inertia_matrix + gravity_torque (grid): ours {t_two:.3f} s, ratio {t_two / t_pin:.3f}x  (goal <= 1x)")


if __name__ == "__main__":
    main()
