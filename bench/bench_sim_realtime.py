"""Realtime mode at 1 kHz: period percentiles and missed deadlines over 30 s (wall).

Starts ``sim`` (mode realtime, 1 kHz) and the G(q) responder as separate processes,
lets them run, stops the sim and prints its own timing statistics: the wall time between
successive period starts of its loop thread (p50, p99, max) and the missed deadlines
(a period that started more than one period late; the schedule is then re-anchored).
Usage: .venv/bin/python bench/bench_sim_realtime.py [seconds]   (default 30)
(uses $ROS_DOMAIN_ID if set, else a free test domain).
"""

import re
import sys
import time

from sim_processes import bench_processes, last_diagnostics, start_responder


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
    with bench_processes("bench_sim_realtime") as (_domain, group):
        start_responder(group)
        time.sleep(2.0)                      # let the responder start before the clock runs
        sim = group.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=realtime", "-p", "publish_rate:=1000.0"])
        time.sleep(seconds)
        group.close()
    line = last_diagnostics(sim, "realtime")
    if line is None:
        return 1
    m = re.search(r"realtime periods (\d+): p50 ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms, "
                  r"missed deadlines (\d+)", line)
    brakes = re.search(r"brake engagements (\d+)", line).group(1)
    sim_t = float(re.search(r"t=([0-9.]+) s simulated", line).group(1))
    print(f"realtime 1 kHz: {m.group(1)} periods; period p50 {m.group(2)} ms, p99 {m.group(3)} ms, "
          f"max {m.group(4)} ms; missed deadlines {m.group(5)}; simulated {sim_t:.3f} s "
          f"in about {seconds:.1f} s wall; brake engagements {brakes}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
