"""The demo's speed: simulated / wall time of the scenario in lockstep (goal >= 1) and its
whole wall time (start-up, scenario, analysis, plots), over a few runs.

Runs ``demo`` exactly as ``ros2 run cea_arm_bringup demo`` does (ament index, lib/<pkg>/<exe>),
each run on a free ROS_DOMAIN_ID with LOCALHOST discovery, bag and output in a temporary
folder, and reads the numbers the demo writes to its summary.json. The ratio compares
simulated with wall time measured in the same run.

    source scripts/env.sh && python bench/bench_demo.py [--runs N] [--realtime] [--markers-off-too]

``--markers-off-too`` alternates runs with the 3D view (the default, ``arm_markers``) and
without it (``--no-markers``) and prints both ratios, measured in the same session.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cea_arm_ros.processes import acquire_domain_id, resolve_executable, ros_environment


def run_once(demo: Path, folder: Path, realtime: bool, markers: bool = True) -> dict:
    domain_id, lock = acquire_domain_id()
    try:
        started = time.monotonic()
        args = [str(demo), "--bag-dir", str(folder)] + (["--realtime"] if realtime else [])
        args += [] if markers else ["--no-markers"]
        done = subprocess.run(args, env=ros_environment(domain_id), capture_output=True, text=True, timeout=600)
        wall = time.monotonic() - started
    finally:
        lock.close()
    if done.returncode not in (0, 1):
        sys.exit(f"demo failed (exit {done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}")
    summary = json.loads(next(folder.glob("demo_*/summary.json")).read_text())
    summary["process_wall"] = wall
    summary["exit"] = done.returncode
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--realtime", action="store_true", help="measure --realtime instead of lockstep")
    parser.add_argument("--markers-off-too", action="store_true",
                        help="alternate runs with and without arm_markers (--no-markers) and compare")
    args = parser.parse_args()
    demo = resolve_executable("cea_arm_bringup", "demo")
    rows, plain = [], []
    for k in range(args.runs):
        for markers in ((True, False) if args.markers_off_too else (True,)):
            with tempfile.TemporaryDirectory() as tmp:
                s = run_once(demo, Path(tmp), args.realtime, markers)
            (rows if markers else plain).append(s)
            print(f"run {k + 1}{'' if markers else ' (--no-markers)'}: exit {s['exit']}, scenario "
                  f"{s['scenario_sim_duration']:.3f} s simulated in {s['scenario_wall_duration']:.3f} s wall -> "
                  f"simulated/wall {s['sim_wall_ratio']:.3f}; whole demo {s['process_wall']:.2f} s wall", flush=True)
    ratio = np.array([r["sim_wall_ratio"] for r in rows])
    whole = np.array([r["process_wall"] for r in rows])
    mode = "realtime" if args.realtime else "lockstep"
    if plain:
        off = np.array([r["sim_wall_ratio"] for r in plain])
        print(f"\n{mode}: simulated/wall median with arm_markers {np.median(ratio):.3f}, without "
              f"{np.median(off):.3f}: with / without {np.median(ratio) / np.median(off):.3f} "
              f"over {len(rows)} pairs")
    print(f"\n{mode}: simulated/wall ratio median {np.median(ratio):.3f} (min {ratio.min():.3f}, "
          f"max {ratio.max():.3f}); goal >= 1 in lockstep: {'MET' if np.median(ratio) >= 1 else 'NOT MET'}")
    print(f"{mode}: whole demo wall time median {np.median(whole):.2f} s (min {whole.min():.2f}, "
          f"max {whole.max():.2f}) over {len(rows)} runs")


if __name__ == "__main__":
    main()
