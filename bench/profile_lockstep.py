"""Where a lockstep period's microseconds go, per process and per thread: sim + the real controller.

Starts ``sim`` (lockstep) and ``controller`` as in ``bench_sim_lockstep.py``, lets the loop
run, then over one window of ``window`` s wall:

* every thread's CPU time (``/proc/<pid>/task/<tid>/stat``: Python threads and the DDS
  threads alike), printed in microseconds per simulated 1 ms period;
* a sampling profile of each process (``py-spy record --nonblocking``: the process is not
  paused; idle samples left out) whose samples of its Python threads are put into buckets by
  the Python frames on their stack (``BUCKETS``: publishing, taking and converting messages,
  physics, control law, executor, the rest), each bucket printed as its share of the Python
  threads' CPU time per period. (``--native`` would name the C++ frames too, but it pauses the
  process for every sample and slows the loop tenfold.)

Python threads share their process's name in ``/proc``, so their CPU is one line; the DDS
threads (``dds.*``) have their own. The figures divide by the periods simulated in the window.

    source scripts/env.sh && python bench/profile_lockstep.py [--window 8] [--rate 250]

(py-spy is in requirements-test.txt; it needs ptrace, e.g. root.)
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sensor_msgs.msg import JointState

from cea_arm_ros.testing import TestNode
from sim_processes import bench_processes, last_diagnostics

#: bucket -> the functions whose frames put a sample there: the frame nearest the sample's leaf
#: that names one of them decides (so a callback's own code is not counted as the executor
#: that called it). ``spin`` is node_main's loop around the executor: a sample whose Python
#: leaf is it was inside the executor's C++ (waiting, taking, converting to Python objects).
BUCKETS = {
    "publish (to Python message, serialize, write)": ("Publisher.publish",),
    "take, read the message into arrays": ("deserialize_message", "SerializedTaker.take_bytes",
                                           "SerializedTaker.take", "JointStateDecoder.arrays",
                                           "ControllerNode._state_arrays", "string_at", "to_ns"),
    "physics (RK4 period, saturation, hard stops)": ("ArmSimulation.advance", "ArmSimulation.saturate"),
    "command checks": ("check_command",),
    "control law, trajectory sampler": ("PdGravityLaw.update", "ComputedTorqueLaw.update", "gravity_function.<locals>.fn",
                                        "TrajectorySampler.sample", "TrajectorySampler.segment_at", "evaluate_polynomial"),
    "the node's own callback code": ("ControllerNode._on_state", "SimNode._on_command", "SimNode._apply",
                                     "SimNode._step_and_publish", "SimNode._publish", "SimNode._advance",
                                     "UpdateTimer.add", "ControllerNode._controller_state_due",
                                     "ControllerStatePublisher.put", "ControllerStatePublisher._run"),
    "take loop of its own (WriterSubscription, intake)": ("WriterSubscription._loop", "ControllerNode._intake_loop"),
    "executor (C++ wait set, take, to Python objects)": ("spin", "Executor._wait_for_ready_callbacks",
                                                         "Executor.wait_for_ready_callbacks", "Context.ok"),
}
FRAME = re.compile(r"^(?P<name>.*?) \((?P<file>[^()]*?)(?::\d+)?\)$")


def thread_cpu(pid: int) -> dict:
    """{thread name: CPU seconds (user + system)} of every thread of ``pid`` (names may repeat: summed)."""
    tick = os.sysconf("SC_CLK_TCK")
    out: dict = collections.Counter()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
            name = (task / "comm").read_text().strip()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        out[name] += (int(fields[11]) + int(fields[12])) / tick
    return out


def bucket_of(frames: list) -> str:
    """The bucket of one sample's stack (root first), or "other Python work"."""
    for frame in reversed(frames):
        name = m.group("name") if (m := FRAME.match(frame)) else frame
        for bucket, names in BUCKETS.items():
            if name in names:
                return bucket
    return "other Python work"


def read_profile(path: Path) -> dict:
    """{Python thread name: Counter(bucket -> samples)} from py-spy's raw (collapsed) output."""
    threads: dict = collections.defaultdict(collections.Counter)
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        frames = stack.split(";")
        name = frames[0].split(":", 1)[-1].strip() if frames[0].startswith("thread") else frames[0]
        threads[name][bucket_of(frames[1:])] += int(count)
    return threads


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--window", type=float, default=8.0, help="wall time profiled [s]")
    parser.add_argument("--rate", type=int, default=250, help="py-spy samples per second")
    args = parser.parse_args()
    py_spy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(py_spy).exists():
        print("profile_lockstep: py-spy not found (pip install -r requirements-test.txt)")
        return 1
    with bench_processes("profile_lockstep") as (domain, group):
        probe = TestNode(domain, "profile_probe")
        stamps = []
        probe.node.create_subscription(JointState, "joint_states",
                                       lambda m: stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), 100)
        sim = group.start("cea_arm_sim", "sim", ["--ros-args", "-p", "mode:=lockstep"], name="sim")
        ctl = group.start("cea_arm_control", "controller", ["--ros-args", "-p", "mode:=lockstep"], name="controller")
        if not probe.spin_until(lambda: stamps and stamps[-1] > 300 * 10**6, 60.0):
            print("profile_lockstep: the loop did not start within 60 s; sim log:\n" + sim.log_text()[-2000:])
            return 1
        procs = {"sim": sim.popen.pid, "controller": ctl.popen.pid}
        folder = Path(tempfile.mkdtemp(prefix="profile_lockstep_"))
        probe.spin(0.05)
        first, clock0 = stamps[-1], time.monotonic()
        cpu0 = {n: thread_cpu(p) for n, p in procs.items()}
        spies = {n: subprocess.Popen([py_spy, "record", "--pid", str(p), "--duration", str(int(args.window)),
                                      "--rate", str(args.rate), "--nonblocking", "--threads", "--format", "raw",
                                      "-o", str(folder / f"{n}.raw")],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
                 for n, p in procs.items()}
        for spy in spies.values():
            spy.wait(timeout=args.window + 60)
        cpu1 = {n: thread_cpu(p) for n, p in procs.items()}
        probe.spin(0.05)
        last, wall = stamps[-1], time.monotonic() - clock0
        probe.close()
        group.stop(ctl)
        group.stop(sim)
        if last_diagnostics(sim, "profile_lockstep") is None:
            return 1
    periods = (last - first) / 1e6     # 1 ms periods simulated in the window
    print(f"window: {wall:.2f} s wall, {periods:.0f} periods simulated ({periods / wall / 1000:.2f}x real time while "
          f"py-spy samples)")
    for name in procs:
        delta = {t: cpu1[name].get(t, 0.0) - cpu0[name].get(t, 0.0) for t in cpu1[name]}
        total = sum(delta.values())
        print(f"\n{name}: {total / periods * 1e6:.0f} us CPU per period in all")
        profile = read_profile(folder / f"{name}.raw")
        for thread, seconds in sorted(delta.items(), key=lambda kv: -kv[1]):
            us = seconds / periods * 1e6
            if us < 1.0:
                continue
            print(f"  thread {thread:16s} {us:6.0f} us/period")
            # The Python threads carry the executable's name (the process's key here).
            samples = sum(profile.values(), collections.Counter()) if thread == name[:15] else None
            if samples:
                n = sum(samples.values())
                for bucket, count in samples.most_common():
                    print(f"      {bucket:36s} {count / n * us:6.0f} us ({count / n:.0%})")
    print(f"\nmachine load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
