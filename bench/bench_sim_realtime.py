"""Realtime mode at 1 kHz: missed deadlines with each real-time measure on and off, in one run.

Starts the G(q) responder once, then for each configuration a fresh ``sim`` (mode realtime,
1 kHz) with the real-time parameters of that configuration (``thread_priority``,
``lock_memory``, ``gc_outside_deadlines``, ``absolute_deadlines``; cea_arm_ros.realtime),
lets it run SECONDS of wall time, stops it and reads its own timing statistics: the wall
time between successive period starts of its loop thread (p50, p99, max) and the missed
deadlines (a period that started more than one period late; the schedule is then
re-anchored). The configurations run one after the other, so they share the machine's
load; the load average is printed with each. First, the machine's own floor: the same
1 kHz deadlines (``cea_arm_ros.realtime.PeriodicDeadlines``, every measure on) in a
process that does nothing else, no ROS, for SECONDS: what no node on this machine can do
better than.

Usage: .venv/bin/python bench/bench_sim_realtime.py [SECONDS] [--load] [--configs a,b,...]
  SECONDS   wall time per configuration (default 20)
  --load    one CPU-bound process per core beside the stack for the whole run
  --configs among: none, priority, mlock, gc, absolute, all, all_but_mlock (default: all of them, in that order)
(uses $ROS_DOMAIN_ID if set, else a free test domain).
"""

import multiprocessing
import os
import re
import sys
import time

from sim_processes import bench_processes, last_diagnostics, start_responder

from cea_arm_ros import realtime

MEASURES = ("thread_priority", "lock_memory", "gc_outside_deadlines", "absolute_deadlines")
OFF = {"thread_priority": "0", "lock_memory": "false", "gc_outside_deadlines": "false",
       "absolute_deadlines": "false"}
ON = {"thread_priority": "50", "lock_memory": "true", "gc_outside_deadlines": "true", "absolute_deadlines": "true"}
CONFIGS = {
    "none": {},
    "priority": {"thread_priority"},
    "mlock": {"lock_memory"},
    "gc": {"gc_outside_deadlines"},
    "absolute": {"absolute_deadlines"},
    "all": set(MEASURES),
    "all_but_mlock": set(MEASURES) - {"lock_memory"},
}


def _spin() -> None:
    while True:
        pass


def _empty_loop(seconds: float, period: float, out) -> None:
    """Child process: the realtime loop's deadlines with every measure on and no work; puts
    (intervals [s], missed deadlines) on ``out``."""
    loop = realtime.apply_to_current_thread(realtime.RealtimeSettings(
        thread_priority=int(ON["thread_priority"]), lock_memory=True, gc_outside_deadlines=True,
        absolute_deadlines=True))
    schedule = realtime.PeriodicDeadlines(period, loop.clock.sleep_until)
    intervals = []
    end = time.monotonic() + seconds
    while True:
        now, interval = schedule.wait()
        intervals.append(interval)
        if now >= end:
            break
        loop.after_deadline_work(time.monotonic())
    loop.close()
    out.put((intervals[1:], schedule.missed, loop.report))


def run_floor(seconds: float) -> dict:
    """The ``_empty_loop`` of ``seconds`` at 1 kHz, as a row of the table."""
    import numpy as np

    out = multiprocessing.Queue()
    load0 = os.getloadavg()[0]
    child = multiprocessing.Process(target=_empty_loop, args=(seconds, 1e-3, out))
    child.start()
    intervals, missed, report = out.get(timeout=seconds + 60.0)
    child.join()
    ms = np.asarray(intervals) * 1e3
    if any("refused" in line for line in report):
        print("  floor: " + "; ".join(report))
    return {"name": "floor (empty loop)", "periods": ms.size, "p50": float(np.percentile(ms, 50)),
            "p99": float(np.percentile(ms, 99)), "max": float(ms.max()), "missed": missed,
            "share": 100.0 * missed / max(ms.size, 1), "load": (load0 + os.getloadavg()[0]) / 2}


def run_config(group, name: str, seconds: float) -> dict | None:
    on = CONFIGS[name]
    args = ["--ros-args", "-p", "mode:=realtime", "-p", "publish_rate:=1000.0"]
    for measure in MEASURES:
        args += ["-p", f"{measure}:={(ON if measure in on else OFF)[measure]}"]
    sim = group.start("cea_arm_sim", "sim", args, name=f"sim_{name}")
    started = time.monotonic()
    while "realtime loop: deadlines" not in sim.log_text():  # the loop thread runs (start-up can take s)
        if time.monotonic() - started > 120.0 or not sim.running:
            print(f"realtime {name}: the sim's loop did not start; log:\n" + sim.log_text()[-2000:])
            return None
        time.sleep(0.2)
    load0 = os.getloadavg()[0]
    time.sleep(seconds)
    group.stop(sim, timeout=10.0)
    load1 = os.getloadavg()[0]
    line = last_diagnostics(sim, f"realtime {name}")
    if line is None:
        return None
    m = re.search(r"realtime periods (\d+): p50 ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms, "
                  r"missed deadlines (\d+)", line)
    refused = [x for x in sim.log_text().splitlines() if "refused" in x and "realtime loop" in x]
    for x in refused:
        print("  " + x.strip())
    periods, missed = int(m.group(1)), int(m.group(5))
    return {"name": name, "periods": periods, "p50": float(m.group(2)), "p99": float(m.group(3)),
            "max": float(m.group(4)), "missed": missed, "share": 100.0 * missed / max(periods, 1),
            "load": (load0 + load1) / 2}


def main() -> int:
    argv = sys.argv[1:]
    load = "--load" in argv
    names = list(CONFIGS)
    if "--configs" in argv:
        names = argv[argv.index("--configs") + 1].split(",")
        unknown = [n for n in names if n not in CONFIGS]
        if unknown:
            print(f"unknown configurations {unknown}; choose among {list(CONFIGS)}")
            return 2
    numbers = [a for a in argv if re.fullmatch(r"[0-9.]+", a)]
    seconds = float(numbers[0]) if numbers else 20.0
    hogs = []
    if load:
        hogs = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(os.cpu_count() or 1)]
        for h in hogs:
            h.start()
    rows = []
    try:
        floor = run_floor(seconds)
        print(f"{floor['name']}: {floor['periods']} periods  p99 {floor['p99']:.4f} ms  max {floor['max']:.3f} ms  "
              f"missed {floor['missed']} ({floor['share']:.3f} %)", flush=True)
        with bench_processes("bench_sim_realtime") as (_domain, group):
            start_responder(group)
            time.sleep(2.0)                      # let the responder start before the clock runs
            for name in names:
                row = run_config(group, name, seconds)
                if row is None:
                    return 1
                rows.append(row)
                print(f"{name:9s} {row['periods']:6d} periods  p50 {row['p50']:.4f} ms  p99 {row['p99']:.4f} ms  "
                      f"max {row['max']:8.3f} ms  missed {row['missed']:5d} ({row['share']:.3f} %)  "
                      f"load {row['load']:.2f}", flush=True)
    finally:
        for h in hogs:
            h.terminate()
    base = rows[0]
    print(f"\nrealtime 1 kHz, {seconds:g} s per configuration, {'one CPU-bound process per core' if load else 'no added load'}"
          f" ({os.cpu_count()} cores), missed deadlines as a ratio to '{base['name']}' of the same run:")
    print("| configuration | periods | p99 [ms] | max [ms] | missed | missed [%] | ratio | load avg |")
    print("|---|---|---|---|---|---|---|---|")
    for r in [floor, *rows]:
        ratio = f"{r['share'] / base['share']:.2f}" if base["share"] > 0 else f"- ('{base['name']}' missed none)"
        print(f"| {r['name']} | {r['periods']} | {r['p99']:.3f} | {r['max']:.1f} | {r['missed']} | {r['share']:.3f} | "
              f"{ratio} | {r['load']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
