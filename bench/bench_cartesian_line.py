"""Planning the report's Cartesian line vs the line's own duration (goal <= 0.1).

The line of Q9-Q11: from q_i = (-pi/2, 0, -pi/2, -pi/2, -pi/2, -pi/2) (tool at
(-0.1, -0.7, 0.3)) to (0.64, -0.10, 1.14) at 1 m/s, 1 ms samples (1271), closed-loop IK
with null-space joint-limit avoidance (default alpha) and per-sample refinement.
Prints planning time / line duration for the compiled kernel and the numpy path (best
of several runs after a warm-up that compiles the kernel).
Usage: .venv/bin/python bench/bench_cartesian_line.py [--sweep]
  --sweep also prints the alpha sweep behind cartesian.DEFAULT_ALPHA.
"""

import sys
import time

import numpy as np

from cea_arm_model import DEFAULT_ALPHA, load_params, plan_cartesian_line
from cea_arm_model.cartesian import limit_margins

Q_I = np.array([-np.pi / 2, 0.0, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi / 2])
X_GOAL = np.array([0.64, -0.10, 1.14])


def best_time(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    params = load_params()
    start = time.perf_counter()
    plan = plan_cartesian_line(params, X_GOAL, Q_I)  # warm-up: compiles (or loads) the kernel
    first = time.perf_counter() - start
    print(f"cartesian line: {len(plan.t)} samples, duration {plan.duration:.4f} s, ok={plan.ok}, "
          f"max path error {plan.max_path_error * 1e3:.4f} mm, limit margin {plan.limit_margin:.4f} rad, "
          f"alpha {DEFAULT_ALPHA:g}")
    print(f"cartesian line: first call (compile or cache load) {first * 1e3:.1f} ms")
    for label, use_numba, repeats in (("numba kernel", None, 20), ("numpy path  ", False, 3)):
        wall = best_time(lambda u=use_numba: plan_cartesian_line(params, X_GOAL, Q_I, use_numba=u), repeats)
        print(f"cartesian line [{label}]: planning {wall * 1e3:.2f} ms, "
              f"planning/duration = {wall / plan.duration:.4f}  (goal <= 0.1)")
    if "--sweep" in sys.argv[1:]:
        print("\nalpha sweep (report's line): ok, min margin [rad] overall / after 0.2 s (joint), "
              "max path error [mm], peak |qdot| [rad/s], peak |qddot| [rad/s^2]")
        for alpha in (0, 1, 2, 3, 5, 7, 10, 15, 20, 30, 50):
            p = plan_cartesian_line(params, X_GOAL, Q_I, alpha=alpha)
            m = limit_margins(params, p.q)
            late = m[p.t > 0.2]
            print(f"  alpha {alpha:5g}: ok={p.ok!s:5} margin {p.limit_margin:+.4f} / {late.min():+.4f} "
                  f"(joint {int(np.argmin(late.min(axis=0))) + 1})  path {p.max_path_error * 1e3:.4f}  "
                  f"qdot {np.abs(p.qdot).max():6.2f}  qddot {np.abs(p.qddot).max():7.1f}")


if __name__ == "__main__":
    main()
