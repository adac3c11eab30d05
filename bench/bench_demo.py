"""The demo's speed and size: simulated / wall time of the scenario in lockstep (goal >= 2.5),
its start-up until "stack up" (goal <= 2.5 s) and whole wall time (start-up, scenario,
analysis, plots, animation; goal <= 8 s), and the peak RSS of each process of the arm's stack
(goal: <= 400 MB in all), over a few runs; at each process's peak, what its RSS holds
(``memory_map.breakdown``: libraries, shared memory, heap) and its PSS.

Runs ``demo`` exactly as ``ros2 run cea_arm_bringup demo`` does (ament index, lib/<pkg>/<exe>),
each run on a free ROS_DOMAIN_ID with LOCALHOST discovery, bag and output in a temporary
folder, and reads the numbers the demo writes to its summary.json, the times of its start-up
progress lines, and each child process's resident set size (``psutil``, every 0.2 s). The
ratio compares simulated with wall time measured in the same run.

    source scripts/env.sh && python bench/bench_demo.py [--runs N] [--realtime] [--markers-off-too]
                                                        [--separate-processes]

The demo runs its nodes in two container processes (``container``: controller, planner and
simulator; recorder and arm_markers) unless ``--separate-processes`` (then passed to the demo too);
the containers' lines are named by their nodes.

``--markers-off-too`` alternates runs with the 3D view (the default, ``arm_markers``) and
without it (``--no-markers``) and prints both ratios, measured in the same session.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

from cea_arm_ros.processes import acquire_domain_id, resolve_executable, ros_environment
from memory_map import breakdown, describe
from timing import load_line


#: The demo's start-up progress lines: (key, text the line starts with after its time).
START_UP = (("peers", "recorder, controller and planner up and connected"),
            ("simulator", "simulator running"), ("stack_up", "stack up"))
#: One arm's stack: the processes the memory goal counts (the demo's default: two containers,
#: ``cea_arm_bringup container``; every node its own with ``--separate-processes``).
STACK = ("container", "sim", "controller", "planner", "recorder", "arm_markers")
GOALS = {"ratio": 2.5, "stack_up": 2.5, "whole": 8.0, "rss": 400.0}


def _node_name(proc) -> str | None:
    """The stack executable a child process runs (lib/<package>/<executable>), a container
    named by its nodes (``container controller+planner+sim``), else None."""
    try:
        command = proc.cmdline()
    except psutil.Error:
        return None
    match = re.search(r"/lib/(cea_arm_\w+)/(\w+)", " ".join(command))
    if not match:
        return None
    if match.group(2) != "container":
        return match.group(2)
    at = next(k for k, arg in enumerate(command) if arg.endswith("/container"))
    rest = command[at + 1:]
    nodes = rest[:rest.index("--ros-args")] if "--ros-args" in rest else rest
    return "container " + "+".join(nodes)


def run_once(demo: Path, folder: Path, realtime: bool, markers: bool = True, separate: bool = False) -> dict:
    domain_id, lock = acquire_domain_id()
    by_pid: dict = {}   # pid -> [executable, peak RSS MB, memory_map.breakdown at (about) that peak]
    try:
        started = time.monotonic()
        args = [str(demo), "--bag-dir", str(folder)] + (["--realtime"] if realtime else [])
        args += [] if markers else ["--no-markers"]
        args += ["--separate-processes"] if separate else []
        log = folder / "demo_stdout.txt"
        with open(log, "w") as out:
            proc = subprocess.Popen(args, env=ros_environment(domain_id), stdout=out, stderr=subprocess.STDOUT)
            parent = psutil.Process(proc.pid)
            while proc.poll() is None and time.monotonic() - started < 600:
                for child in parent.children(recursive=True):
                    name = _node_name(child)
                    if name is not None:
                        try:
                            rss = child.memory_info().rss / 2**20
                            seen = by_pid.setdefault(child.pid, [name, 0.0, None])
                            seen[0] = name   # a child read between its fork and its exec had the demo's name
                            if rss > seen[1]:
                                if seen[2] is None or rss > seen[2][1] + 2.0:   # a new peak: what it holds
                                    seen[2] = breakdown(child.pid)
                                seen[1] = rss
                        except (psutil.Error, OSError):
                            pass
                time.sleep(0.2)
            returncode = proc.wait(timeout=30)
        wall = time.monotonic() - started
    finally:
        lock.close()
    text = log.read_text()
    if returncode not in (0, 1):
        sys.exit(f"demo failed (exit {returncode}):\n{text[-3000:]}")
    summary = json.loads(next(folder.glob("demo_*/summary.json")).read_text())
    summary["process_wall"] = wall
    summary["exit"] = returncode
    peak, parts = {}, {}   # per executable, its largest process (one of each in the stack)
    for name, rss, parts_at_peak in by_pid.values():
        rss = max(rss, parts_at_peak[1] if parts_at_peak is not None else 0.0)   # smaps read at its peak
        if rss > peak.get(name, 0.0) and parts_at_peak is not None:
            peak[name], parts[name] = rss, parts_at_peak
    summary["rss"] = {n: mb for n, mb in peak.items() if n.split()[0] in STACK}
    summary["memory"] = {n: p for n, p in parts.items() if n.split()[0] in STACK}
    summary["others"] = {n: mb for n, mb in peak.items() if n.split()[0] not in STACK}
    for key, line in START_UP:
        found = re.search(r"\[demo +([0-9.]+) s\] " + re.escape(line), text)
        summary[key] = float(found.group(1)) if found else float("nan")
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--realtime", action="store_true", help="measure --realtime instead of lockstep")
    parser.add_argument("--separate-processes", action="store_true",
                        help="run the demo with --separate-processes (the controller and the simulator as two)")
    parser.add_argument("--markers-off-too", action="store_true",
                        help="alternate runs with and without arm_markers (--no-markers) and compare")
    args = parser.parse_args()
    demo = resolve_executable("cea_arm_bringup", "demo")
    rows, plain = [], []
    for k in range(args.runs):
        for markers in ((True, False) if args.markers_off_too else (True,)):
            with tempfile.TemporaryDirectory() as tmp:
                s = run_once(demo, Path(tmp), args.realtime, markers, args.separate_processes)
            (rows if markers else plain).append(s)
            print(f"run {k + 1}{'' if markers else ' (--no-markers)'}: exit {s['exit']}, scenario "
                  f"{s['scenario_sim_duration']:.3f} s simulated in {s['scenario_wall_duration']:.3f} s wall -> "
                  f"simulated/wall {s['sim_wall_ratio']:.3f}; whole demo {s['process_wall']:.2f} s wall", flush=True)
            print(f"  start-up: recorder, controller and planner connected at {s['peers']:.2f} s, simulator running "
                  f"at {s['simulator']:.2f} s, stack up at {s['stack_up']:.2f} s", flush=True)
            print("  peak RSS: " + ", ".join(f"{n} {mb:.0f} MB" for n, mb in sorted(s["rss"].items()))
                  + f"; in all {sum(s['rss'].values()):.0f} MB", flush=True)
            for name, (categories, rss, pss) in sorted(s["memory"].items()):
                print(f"    {name} at its peak: RSS {rss:.0f} MB = {describe(categories)}; PSS {pss:.0f} MB", flush=True)
            print(f"  PSS in all (shared pages counted once): "
                  f"{sum(pss for _, _, pss in s['memory'].values()):.0f} MB"
                  + "".join(f"; not in the stack: {n} {mb:.0f} MB" for n, mb in sorted(s["others"].items())),
                  flush=True)
    ratio = np.array([r["sim_wall_ratio"] for r in rows])
    whole = np.array([r["process_wall"] for r in rows])
    mode = "realtime" if args.realtime else "lockstep"
    if plain:
        off = np.array([r["sim_wall_ratio"] for r in plain])
        print(f"\n{mode}: simulated/wall median with arm_markers {np.median(ratio):.3f}, without "
              f"{np.median(off):.3f}: with / without {np.median(ratio) / np.median(off):.3f} "
              f"over {len(rows)} pairs")
    stack_up = np.array([r["stack_up"] for r in rows])
    rss = np.array([sum(r["rss"].values()) for r in rows])
    pss = np.array([sum(p for _, _, p in r["memory"].values()) for r in rows])

    def verdict(ok: bool) -> str:
        return "MET" if ok else "NOT MET"

    print(f"\n{mode}: simulated/wall ratio median {np.median(ratio):.3f} (min {ratio.min():.3f}, "
          f"max {ratio.max():.3f}); goal >= {GOALS['ratio']:g} in lockstep: {verdict(np.median(ratio) >= GOALS['ratio'])}")
    print(f"{mode}: start until stack up median {np.median(stack_up):.2f} s (min {stack_up.min():.2f}, max "
          f"{stack_up.max():.2f}); goal <= {GOALS['stack_up']:g} s: {verdict(np.median(stack_up) <= GOALS['stack_up'])}")
    print(f"{mode}: whole demo wall time median {np.median(whole):.2f} s (min {whole.min():.2f}, "
          f"max {whole.max():.2f}) over {len(rows)} runs; goal <= {GOALS['whole']:g} s: "
          f"{verdict(np.median(whole) <= GOALS['whole'])}")
    print(f"{mode}: peak RSS of the stack's processes, in all, median {np.median(rss):.0f} MB; goal <= "
          f"{GOALS['rss']:g} MB: {verdict(np.median(rss) <= GOALS['rss'])}; PSS in all (what the machine gives "
          f"them) median {np.median(pss):.0f} MB")
    print(load_line())


if __name__ == "__main__":
    main()
