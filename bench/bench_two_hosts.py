"""What the network costs the 1 kHz loop: simulator and controller on two hosts vs one (needs root).

Runs the stack's simulator and controller (the launch file's nodes, stack.yaml) in three
placements, inside two network namespaces joined by a veth pair (cea_arm_ros.netns: the
"robot" and the "workstation"; nothing leaves them), in one run, interleaved:

* ``one host, SHM``: both on the robot, Fast DDS's default transports (shared memory);
* ``one host, UDP``: both on the robot, UDPv4 only (config/fastdds_udp.xml);
* ``two hosts, UDP``: simulator on the robot, controller on the workstation, UDPv4 over the veth.

For each: lockstep for ``window`` s (the simulator's own simulated/wall since the first
command; wall per period = one round trip state -> controller -> command plus both
computations), then realtime for ``window`` s (its period p50/p99/max, missed deadlines,
brake engagements). Prints the table, the ratios against ``one host, SHM`` measured in the
same run, and what one-way link delays of 0.5 ms and 2 ms would do to the lockstep ratio
(``tc netem`` is used when the kernel has it; otherwise computed from the measured budget),
and, from the model alone, the realtime tracking error of the report's quintic when each
command lands 0-5 periods after its state (``late_command_tracking``).
Usage: sudo .venv/bin/python bench/bench_two_hosts.py [window_s (default 8)] [rounds (default 1)]
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections import deque
from pathlib import Path

import numpy as np
from ament_index_python.packages import get_package_share_directory

from cea_arm_bringup.launch_xml import load_launch, stack_launch_file
from cea_arm_model.gains import designed_gains
from cea_arm_model import gravity_torque, load_params, quintic
from cea_arm_model.constants import TRACKING_TOLERANCE
from cea_arm_model.control_law import pd_gravity_torque
from cea_arm_report.scenario import load_report_scenario
from cea_arm_model.simulation import ArmSimulation
from cea_arm_ros.netns import TwoHosts, unavailable_reason
from cea_arm_ros.processes import ProcessGroup, acquire_domain_id, resolve_executable, ros_environment

UDP_PROFILE = Path(get_package_share_directory("cea_arm_bringup")) / "config" / "fastdds_udp.xml"
PLACEMENTS = {  # name: (host of the simulator, host of the controller, UDP only)
    "one host, SHM": (TwoHosts.ROBOT, TwoHosts.ROBOT, False),
    "one host, UDP": (TwoHosts.ROBOT, TwoHosts.ROBOT, True),
    "two hosts, UDP": (TwoHosts.ROBOT, TwoHosts.WORKSTATION, True),
}
STARTUP = 4.0   # s of wall time given to discovery before the window
DELAYS_MS = (0.5, 2.0)


def _environment(domain: int, udp_only: bool) -> dict:
    env = ros_environment(domain, discovery_range="SUBNET")  # inside the namespaces: the veth only
    for name in ("ROS_STATIC_PEERS", "FASTDDS_BUILTIN_TRANSPORTS", "FASTRTPS_DEFAULT_PROFILES_FILE",
                 "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(name, None)
    if udp_only:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(UDP_PROFILE)
    return env


def _run(hosts: TwoHosts, domain: int, placement: str, mode: str, window: float, log_dir: Path) -> dict:
    """One run: the sim's diagnostics numbers (see ``_parse``)."""
    sim_host, ctl_host, udp_only = PLACEMENTS[placement]
    nodes = {n.name: n for n in load_launch(stack_launch_file(), {"mode": mode, "record": "false",
                                                                   "start_subscribers": "1"})}
    with ProcessGroup(env=_environment(domain, udp_only), log_dir=log_dir) as group:
        procs = {}
        for name, host in (("cea_arm_controller", ctl_host), ("cea_arm_sim", sim_host)):
            node = nodes[name]
            procs[name] = group.start_command(
                [*hosts.exec_prefix(host), str(resolve_executable(node.package, node.executable)),
                 *node.ros_arguments()], name=f"{placement.replace(', ', '_').replace(' ', '_')}_{name}_{mode}")
        sim = procs["cea_arm_sim"]
        deadline = time.monotonic() + 120.0
        while "mode=" not in sim.log_text():  # constructed: imports done (slow on a loaded machine)
            if time.monotonic() > deadline or not sim.running:
                raise RuntimeError(f"{placement} {mode}: the simulator did not start; its log:\n{sim.log_text()[-2000:]}")
            time.sleep(0.1)
        time.sleep(STARTUP + window)
        group.close(timeout=10.0)
    return _parse(procs["cea_arm_sim"].log_text())


def _parse(log: str) -> dict:
    lines = [x for x in log.splitlines() if "diagnostics:" in x]
    if not lines:
        raise RuntimeError("the simulator wrote no diagnostics line; its log:\n" + log[-2000:])
    line, out = lines[-1], {}
    m = re.search(r"since the first command: ([0-9.]+) s simulated in ([0-9.]+) s wall", line)
    if m:
        out["ratio"] = float(m.group(1)) / float(m.group(2))
        out["wall_per_period_us"] = float(m.group(2)) / float(m.group(1)) * 1e3
    m = re.search(r"realtime periods (\d+): p50 ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms, "
                  r"missed deadlines (\d+)", line)
    if m:
        out.update(periods=int(m.group(1)), p50=float(m.group(2)), p99=float(m.group(3)), max=float(m.group(4)),
                   missed=int(m.group(5)))
    out["brakes"] = int(re.search(r"brake engagements (\d+)", line).group(1))
    return out


def late_command_tracking(lag: int) -> np.ndarray:
    """Max |q - q_ref| per joint (6,) [rad] over the report's quintic q_di -> q_df (and 0.2 s
    after it) when each command is applied ``lag`` periods after the state it answers
    (0: lockstep; realtime: the first 1 ms tick after it arrives, so ceil(round trip / 1 ms)).

    The model alone (no ROS): the simulator's core (ArmSimulation, 0.1 ms RK4 steps, zero-order
    hold over each 1 ms period), the controller's PD + gravity law with the stack's gains.
    """
    params, rep = load_params(), load_report_scenario()
    kp, kd = designed_gains()
    sim = ArmSimulation(params, 1e-4, 1000.0, rep.q_di)
    sim.warm_up()
    hold = gravity_torque(params, rep.q_di)
    queue = deque([hold] * lag)
    worst = np.zeros(6)
    for i in range(int(round((rep.t_f + 0.2) / 1e-3))):
        q_ref, qd_ref, _ = quintic(rep.q_di, rep.q_df, rep.t_f, min(i * 1e-3, rep.t_f))
        worst = np.maximum(worst, np.abs(q_ref - sim.q))
        tau, _ = pd_gravity_torque(sim.q, sim.qdot, q_ref, qd_ref, gravity_torque(params, sim.q), kp, kd,
                                   params.torque_limit)
        queue.append(tau)
        sim.advance(queue.popleft())
    return worst


def _netem_available(hosts: TwoHosts) -> bool:
    done = subprocess.run(["tc", "-n", hosts.namespaces[TwoHosts.ROBOT], "qdisc", "add", "dev",
                           hosts.links[TwoHosts.ROBOT], "root", "netem", "delay", "0ms"],
                          capture_output=True, text=True)
    if done.returncode == 0:
        subprocess.run(["tc", "-n", hosts.namespaces[TwoHosts.ROBOT], "qdisc", "del", "dev",
                        hosts.links[TwoHosts.ROBOT], "root"], capture_output=True)
    return done.returncode == 0


def _set_delay(hosts: TwoHosts, delay_ms: float | None) -> None:
    """One-way delay on both veth ends (``None``: none)."""
    for host in (TwoHosts.ROBOT, TwoHosts.WORKSTATION):
        base = ["tc", "-n", hosts.namespaces[host], "qdisc"]
        subprocess.run([*base, "del", "dev", hosts.links[host], "root"], capture_output=True)
        if delay_ms is not None:
            subprocess.run([*base, "add", "dev", hosts.links[host], "root", "netem", "delay", f"{delay_ms}ms"],
                           check=True, capture_output=True)


def main() -> int:
    window = float(sys.argv[1]) if len(sys.argv) > 1 else 8.0
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    reason = unavailable_reason()
    if reason is not None:
        print(f"bench_two_hosts: cannot make the two hosts: {reason}")
        return 1
    domain, lock = acquire_domain_id()
    log_root = Path(tempfile.mkdtemp(prefix="bench_two_hosts_"))
    results = {name: {"lockstep": [], "realtime": []} for name in PLACEMENTS}
    delayed = {}
    try:
        with TwoHosts() as hosts:
            for k in range(rounds):
                for name in PLACEMENTS:
                    for mode in ("lockstep", "realtime"):
                        out = _run(hosts, domain, name, mode, window, log_root / f"r{k}")
                        results[name][mode].append(out)
                        print(f"  round {k + 1}/{rounds} {name:15s} {mode:8s} {out}", flush=True)
            netem = _netem_available(hosts)
            if netem:
                for delay in DELAYS_MS:
                    _set_delay(hosts, delay)
                    for mode in ("lockstep", "realtime"):
                        delayed[(delay, mode)] = _run(hosts, domain, "two hosts, UDP", mode, window,
                                                      log_root / f"delay{delay}")
                    _set_delay(hosts, None)
    finally:
        lock.close()
    load = os.getloadavg()[0]

    med = lambda name, mode, key: statistics.median(r[key] for r in results[name][mode])  # noqa: E731
    print(f"\nbench_two_hosts: {rounds} round(s) of {window:.0f} s per run; load average {load:.2f} on "
          f"{os.cpu_count()} cores; logs in {log_root}")
    print(f"{'placement':16s} {'lockstep sim/wall':>17s} {'wall/period':>12s} | {'realtime p50':>12s} "
          f"{'p99':>9s} {'max':>9s} {'missed':>7s} {'brakes':>6s}")
    for name in PLACEMENTS:
        print(f"{name:16s} {med(name, 'lockstep', 'ratio'):17.3f} {med(name, 'lockstep', 'wall_per_period_us'):9.0f} us"
              f" | {med(name, 'realtime', 'p50'):9.4f} ms {med(name, 'realtime', 'p99'):6.3f} ms "
              f"{med(name, 'realtime', 'max'):6.1f} ms {med(name, 'realtime', 'missed'):7.0f} "
              f"{med(name, 'realtime', 'brakes'):6.0f}")
    ref = "one host, SHM"
    for name in list(PLACEMENTS)[1:]:
        print(f"ratio {name} / {ref}: lockstep sim/wall x{med(name, 'lockstep', 'ratio') / med(ref, 'lockstep', 'ratio'):.3f}, "
              f"wall per period x{med(name, 'lockstep', 'wall_per_period_us') / med(ref, 'lockstep', 'wall_per_period_us'):.3f}, "
              f"realtime p99 x{med(name, 'realtime', 'p99') / med(ref, 'realtime', 'p99'):.3f}, "
              f"missed deadlines x{(med(name, 'realtime', 'missed') + 1) / (med(ref, 'realtime', 'missed') + 1):.3f} (+1 each)")
    budget = med("two hosts, UDP", "lockstep", "wall_per_period_us")
    if delayed:
        for delay in DELAYS_MS:
            lock_out, rt_out = delayed[(delay, "lockstep")], delayed[(delay, "realtime")]
            print(f"netem {delay} ms one way: lockstep sim/wall {lock_out['ratio']:.3f} "
                  f"(budget {lock_out['wall_per_period_us']:.0f} us/period); realtime p99 {rt_out['p99']:.3f} ms, "
                  f"brakes {rt_out['brakes']}")
    else:
        print("tc netem is not available on this kernel (no sch_netem): the delays are computed, not measured.")
        for delay in DELAYS_MS:
            per_period = budget + 2e3 * delay          # lockstep: one round trip per period
            print(f"  {delay} ms one way: lockstep {budget:.0f} + 2 x {delay * 1e3:.0f} = {per_period:.0f} us per "
                  f"1 ms period -> sim/wall {1e3 / per_period:.3f} (x{budget / per_period:.3f} of the two-hosts "
                  f"run); realtime: each command lands {2 * delay:.0f} period(s) later than without the delay")
    # Realtime: a command is applied on the first 1 ms tick after it arrives, so ``lag`` =
    # ceil(round trip / 1 ms) periods after its state: 1 on one host (round trip < 1 ms), and
    # a one-way delay d adds 2d: lag 2 at 0.5 ms, 5 at 2 ms. What that does to the tracking:
    print("realtime tracking error with late commands (the model, the report's quintic q_di -> q_df, the stack's gains):")
    base = late_command_tracking(1)
    for lag, what in ((0, "lockstep"), (1, "realtime, one host (round trip < 1 ms)"),
                      (2, "realtime, + 0.5 ms one way"), (3, ""), (4, ""), (5, "realtime, + 2 ms one way")):
        err = base if lag == 1 else late_command_tracking(lag)
        verdict = "within" if err.max() < TRACKING_TOLERANCE else "OVER"
        print(f"  lag {lag} period(s) {what:40s} max error {err.max():.4f} rad (x{err.max() / base.max():.2f} of lag 1; "
              f"{verdict} {TRACKING_TOLERANCE} rad), per joint {np.round(err, 4).tolist()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
