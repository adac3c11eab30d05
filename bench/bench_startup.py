"""Where a node's start-up goes: interpreter, imports, numba and its cached kernels, the node.

For each of the stack's nodes, a fresh process (``python -c``, the stack's environment) times
its own phases with ``time.perf_counter`` and prints them: the interpreter up to the first
line (its start and exit: the wall time less the phases it timed), ``import rclpy`` and the
message packages, the node's module (``cea_arm_sim.sim_node``, ...), for the nodes that run
the model's kernels ``import numba`` (``cea_arm_model.backend.kernels``), then the node built
after ``rclpy.init`` (its parameters, publishers and subscriptions, the numba kernels it loads
from the on-disk cache), and the process's CPU time. The floor, in the
same run: a bare rclpy node (``rclpy.init`` + ``create_node``). Medians over ``--runs``; each
node's total is also printed as a ratio to the floor's. Discovery (until a new process has
found its peers) is ``bench_discovery.py``'s.

    source scripts/env.sh && python bench/bench_startup.py [--runs 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from cea_arm_ros.processes import acquire_domain_id, ros_environment
from timing import load_line

#: node key -> (module, how to build the node in the child after rclpy.init, whether it runs the
#: model's numba kernels).
NODES = {
    "floor (bare rclpy node)": (None, "rclpy.create_node('bench_floor')", False),
    "sim": ("cea_arm_sim.sim_node", "mod.SimNode()", True),
    "controller": ("cea_arm_control.controller_node", "mod.ControllerNode(False)", True),
    "planner": ("cea_arm_planner.planner_node", "mod.PlannerNode()", True),
    "recorder": ("cea_arm_bag.recorder", "mod.Recorder()", False),
    "arm_markers": ("cea_arm_bringup.arm_markers", "mod.ArmMarkers()", False),
}
PHASES = ("interpreter", "rclpy + messages", "node module", "numba", "node built", "in all")

CHILD = """
import time, json, os
t = {{}}
t0 = time.perf_counter()
import rclpy, sensor_msgs.msg, trajectory_msgs.msg, diagnostic_msgs.msg, rosgraph_msgs.msg
t["rclpy + messages"] = time.perf_counter() - t0; t0 = time.perf_counter()
mod = __import__({module!r}, fromlist=["x"]) if {module!r} else None
t["node module"] = time.perf_counter() - t0; t0 = time.perf_counter()
if {numba}:
    from cea_arm_model import backend
    backend.kernels()
t["numba"] = time.perf_counter() - t0; t0 = time.perf_counter()
rclpy.init(args=["bench", "--ros-args", *{ros_args!r}])
node = {build}
t["node built"] = time.perf_counter() - t0
cpu = os.times()
t["cpu"] = cpu.user + cpu.system
print("PHASES " + json.dumps(t), flush=True)
node.destroy_node()
os._exit(0)
"""


def run_child(module, build, numba, env, ros_args) -> dict:
    """One fresh process: its phases [s] (``interpreter``: its wall time less the phases it timed,
    i.e. the interpreter's start and exit) and its CPU."""
    launch = time.perf_counter()
    code = CHILD.format(module=module or "", build=build, numba=numba, ros_args=list(ros_args))
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    wall = time.perf_counter() - launch
    line = next((x for x in proc.stdout.splitlines() if x.startswith("PHASES ")), None)
    if line is None:
        raise RuntimeError(f"{module}: no phases (exit {proc.returncode}):\n{proc.stderr[-2000:]}")
    phases = json.loads(line[len("PHASES "):])
    measured = sum(phases[k] for k in PHASES[1:5])
    phases["interpreter"] = wall - measured          # start, site, and the exit after printing
    phases["in all"] = wall
    return phases


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    domain, lock = acquire_domain_id()
    folder = tempfile.mkdtemp(prefix="bench_startup_")
    try:
        env = ros_environment(domain)
        rows = {name: [] for name in NODES}
        for _ in range(args.runs):        # interleaved: each node once per round
            for name, (module, build, numba) in NODES.items():
                for f in os.listdir(folder):
                    os.remove(os.path.join(folder, f))
                ros_args = ["-p", f"output:={os.path.join(folder, 'run.mcap')}"] if name == "recorder" else []
                rows[name].append(run_child(module, build, numba, env, ros_args))
    finally:
        lock.close()
    floor = np.median([r["in all"] for r in rows["floor (bare rclpy node)"]])
    print(f"median of {args.runs} runs, seconds (wall), and the process's CPU:")
    print(f"{'':26s}" + "".join(f"{p:>18s}" for p in PHASES) + f"{'CPU':>8s}{'/ floor':>9s}")
    for name, runs in rows.items():
        med = {p: float(np.median([r[p] for r in runs])) for p in (*PHASES, "cpu")}
        print(f"{name:26s}" + "".join(f"{med[p]:18.3f}" for p in PHASES) + f"{med['cpu']:8.2f}"
              f"{med['in all'] / floor:8.2f}x")
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
