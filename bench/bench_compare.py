"""``bag compare``'s time per minute of recording, against reading the two bags alone.

Writes a synthetic 1 kHz run of ``--seconds`` simulated seconds (joint_states, tracking_error,
effort_commands, /clock: the recorder's 1 kHz topics) twice, the second with one tracking error
changed, then times, in the same run: ``compare_bags`` on the pair (reading both, aligning,
the differences and each run's facts), and the floor, ``load_run`` of both bags (the reading
any comparison needs), median of ``--repeats``. Prints seconds per minute of recording and the
ratio to the floor. The overlay plots (``bag compare`` without ``--no-plots``) are timed too.

    source scripts/env.sh && python bench/bench_compare.py [--seconds 60] [--repeats 3]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "cea_arm_bag" / "test"))
from bag_helpers import write_run  # noqa: E402
from cea_arm_bag.compare import EXACT, compare_bags  # noqa: E402
from cea_arm_bag.compare_plot import plot_comparison  # noqa: E402
from cea_arm_bag.reader import BagReader  # noqa: E402
from cea_arm_bag.run_data import load_run  # noqa: E402
from cea_arm_model import load_params  # noqa: E402
from timing import load_line  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds of the run")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    arm = load_params()
    n = int(args.seconds * 1000)
    with tempfile.TemporaryDirectory() as tmp:
        a, b = Path(tmp) / "a.mcap", Path(tmp) / "b.mcap"
        write_run(a, n, seed=1)
        write_run(b, n, seed=1, error_joint=1, error=0.2)
        print(f"two runs of {args.seconds:g} s ({n} states each, {a.stat().st_size / 2**20:.1f} MB each)")
        floor, compare, plots = [], [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            for path in (a, b):
                with BagReader(path) as bag:
                    load_run(bag, arm.joint_names)
            floor.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            result = compare_bags(a, b, arm.joint_names, arm.torque_limit, EXACT)
            compare.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            plot_comparison(result, arm.joint_names, Path(tmp) / "plots")
            plots.append(time.perf_counter() - t0)
    per_minute = 60.0 / args.seconds
    f, c, p = (float(np.median(x)) for x in (floor, compare, plots))
    print(f"reading both bags (floor): {f:.2f} s, {f * per_minute:.2f} s per minute of recording")
    print(f"compare_bags: {c:.2f} s, {c * per_minute:.2f} s per minute of recording, {c / f:.2f}x the floor")
    print(f"overlay plots: {p:.2f} s")
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
