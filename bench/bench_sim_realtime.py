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
import tempfile
import time
from pathlib import Path

from cea_arm_ros.processes import ProcessGroup, domain_id_from_environment, ros_environment


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
    domain, lock = domain_id_from_environment()
    log_dir = Path(tempfile.mkdtemp(prefix="bench_sim_realtime_"))
    with ProcessGroup(env=ros_environment(domain), log_dir=log_dir) as group:
        group.start_command([sys.executable, "-m", "cea_arm_control.gravity_responder"], name="responder")
        time.sleep(2.0)                      # let the responder start before the clock runs
        sim = group.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=realtime", "-p", "publish_rate:=1000.0"])
        time.sleep(seconds)
        group.close()
    lines = [x for x in sim.log_text().splitlines() if "diagnostics:" in x]
    if not lines:
        print("realtime: no diagnostics line; sim log:\n" + sim.log_text()[-2000:])
        return 1
    print(lines[-1])
    m = re.search(r"realtime periods (\d+): p50 ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms, "
                  r"missed deadlines (\d+)", lines[-1])
    brakes = re.search(r"brake engagements (\d+)", lines[-1]).group(1)
    sim_t = float(re.search(r"t=([0-9.]+) s simulated", lines[-1]).group(1))
    print(f"realtime 1 kHz: {m.group(1)} periods; period p50 {m.group(2)} ms, p99 {m.group(3)} ms, "
          f"max {m.group(4)} ms; missed deadlines {m.group(5)}; simulated {sim_t:.3f} s "
          f"in about {seconds:.1f} s wall; brake engagements {brakes}")
    if lock is not None:
        lock.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
