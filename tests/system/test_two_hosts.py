"""The stack split over two hosts, made on this machine with two network namespaces (needs root).

Host "robot" and host "workstation" are network namespaces joined by a veth pair
(cea_arm_ros.netns.TwoHosts, made and removed by the fixture, pass or fail). Every process
of these tests runs inside one of them, with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (from
a namespace that reaches the veth only) and Fast DDS's transports set to UDPv4 only
(the shipped profile config/fastdds_udp.xml), so no shared memory joins the hosts: what crosses goes
over the veth as RTPS over UDP. Skipped, with the reason, where namespaces cannot be made;
the captures need tcpdump (installed by .ci/run).

* The demo's scenario with ``--part robot`` (simulator, controller) on one host and
  ``--part workstation`` (recorder, planner, the demo's node) on the other: the demo passes,
  its bag passes ``bag check`` with no message lost, the veth carries the RTPS traffic (at
  least the bytes of every recorded state), the machine's own interfaces none of it.
* The link down for 2 s with the controller across it, realtime: the simulator brakes,
  nothing crashes, the loop and a new goal go through once the link is back, and the
  recorder's count of lost messages is the gap in the bag.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from cea_arm_bringup.launch_xml import load_launch, stack_launch_file
from cea_arm_model.gains import designed_gains
from cea_arm_report.scenario import load_report_scenario
from cea_arm_ros.netns import ROBOT_ADDRESS, WORKSTATION_ADDRESS, TwoHosts
from cea_arm_ros.processes import resolve_executable

PROBE = Path(__file__).with_name("two_hosts_probe.py")
#: RTPS port numbers (DDS's well-known ports, PB + DG * domain + offsets): 250 per domain.
PORT_BASE, DOMAIN_GAIN = 7400, 250


def _rtps_filter(domain_id: int) -> str:
    """tcpdump filter: UDP to or from the RTPS ports of ``domain_id`` (so other domains' traffic is left out)."""
    low = PORT_BASE + DOMAIN_GAIN * domain_id
    return f"udp and portrange {low}-{low + DOMAIN_GAIN - 1}"


def _run_on(hosts, group, host, package, executable, args, name):
    return group.start_command([*hosts.exec_prefix(host), str(resolve_executable(package, executable)),
                                *map(str, args)], name=name)


class Capture:
    """tcpdump on one interface, writing ``out``: inside a namespace with ``prefix`` = its
    ``exec_prefix``, on the machine itself without."""

    def __init__(self, group, out: Path, interface: str, bpf: str, prefix=()):
        self.out, self.interface = out, interface
        self.proc = group.start_command([*prefix, shutil.which("tcpdump"), "-i", interface, "-n", "-U",
                                         "-w", str(out), bpf], name=f"tcpdump_{interface}")

    def stop(self) -> None:
        if self.proc.running:
            self.proc.popen.send_signal(signal.SIGINT)
            self.proc.popen.wait(timeout=10)


def _start_captures(hosts, group, tmp_path, domain_id):
    """(veth capture in the workstation, captures on every interface of the machine that is up)."""
    if shutil.which("tcpdump") is None:
        pytest.skip("tcpdump is not installed: cannot capture traffic (.ci/run installs it)")
    bpf = _rtps_filter(domain_id)
    ws = TwoHosts.WORKSTATION
    veth = Capture(group, tmp_path / "veth.pcap", hosts.links[ws], bpf, hosts.exec_prefix(ws))
    root = "/sys/class/net"
    machine = []
    for name in sorted(os.listdir(root)):
        state = (Path(root) / name / "operstate").read_text().strip()
        if name == "lo" or state != "down":
            machine.append(Capture(group, tmp_path / f"machine_{name}.pcap", name, bpf))
    time.sleep(1.0)
    for cap in [veth, *machine]:
        if not cap.proc.running:
            pytest.skip(f"tcpdump cannot capture on {cap.interface}: {cap.proc.log_text().strip()[:200]}")
    return veth, machine


def _udp_packets(path: Path):
    """[(source address, destination address, UDP payload)] of an Ethernet pcap file (tcpdump -w)."""
    data = path.read_bytes()
    magic = data[:4]
    endian = {b"\xd4\xc3\xb2\xa1": "<", b"\xa1\xb2\xc3\xd4": ">",
              b"\x4d\x3c\xb2\xa1": "<", b"\xa1\xb2\x3c\x4d": ">"}[magic]
    linktype = struct.unpack(endian + "I", data[20:24])[0]
    assert linktype == 1, f"{path}: link type {linktype}, expected Ethernet (1)"
    packets, pos = [], 24
    while pos + 16 <= len(data):
        caplen = struct.unpack(endian + "I", data[pos + 8:pos + 12])[0]
        frame = data[pos + 16:pos + 16 + caplen]
        pos += 16 + caplen
        if len(frame) < 14 + 20 or frame[12:14] != b"\x08\x00":
            continue
        ip = frame[14:]
        header = (ip[0] & 0x0F) * 4
        if ip[9] != 17:
            continue
        src, dst = ".".join(map(str, ip[12:16])), ".".join(map(str, ip[16:20]))
        packets.append((src, dst, ip[header + 8:]))
    return packets


def _pcap_count(path: Path) -> int:
    read = subprocess.run([shutil.which("tcpdump"), "-n", "-r", str(path)], capture_output=True, text=True,
                          timeout=60)
    return len([line for line in read.stdout.splitlines() if line.strip()])


def _topic_payloads(bag: Path, topic: str) -> list:
    """[(log time ns, serialized message)] of ``topic`` in an MCAP bag (read with the mcap library)."""
    from mcap.reader import make_reader

    with open(bag, "rb") as fh:
        return [(m.log_time, m.data) for _, _, m in make_reader(fh).iter_messages(topics=[topic])]


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_demo_across_two_hosts(on_hosts, tmp_path, ros_domain_id):
    hosts, group = on_hosts
    veth, machine = _start_captures(hosts, group, tmp_path, ros_domain_id)
    common = ["--discovery-range", "SUBNET"]
    robot = _run_on(hosts, group, TwoHosts.ROBOT, "cea_arm_bringup", "demo",
                    ["--part", "robot", "--bag-dir", tmp_path / "robot", *common], "demo_robot")
    ws = _run_on(hosts, group, TwoHosts.WORKSTATION, "cea_arm_bringup", "demo",
                 ["--part", "workstation", "--bag-dir", tmp_path / "bags", "--no-plots", *common], "demo_workstation")
    code = ws.popen.wait(timeout=200)
    assert code == 0, f"the workstation's demo exited {code}:\n{ws.log_text()[-4000:]}"
    assert robot.popen.wait(timeout=30) == 0, robot.log_text()[-3000:]
    for cap in [veth, *machine]:
        cap.stop()

    # The robot part started the loop, the workstation part the rest (the launch file's part).
    started = lambda proc: set(re.findall(r"started \S+ (\S+) \(pid", proc.log_text()))  # noqa: E731
    assert started(robot) == {"controller", "sim"}, robot.log_text()
    assert started(ws) == {"recorder", "planner", "arm_markers"}, ws.log_text()

    bags = sorted((tmp_path / "bags").glob("demo_*.mcap"))
    assert len(bags) == 1, bags
    check = subprocess.run([*hosts.exec_prefix(TwoHosts.WORKSTATION), str(resolve_executable("cea_arm_bag", "bag")),
                            "check", str(bags[0])], capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    assert "PASS" in check.stdout
    recorder_log = (bags[0].with_suffix("") / "logs" / "recorder.log").read_text()
    assert "closed" in recorder_log and "never received" not in recorder_log, recorder_log[-2000:]

    # The hosts talked over the veth: RTPS both ways, and at least the bytes of every state recorded.
    packets = [p for p in _udp_packets(veth.out) if p[2][:4] == b"RTPS"]
    to_ws = [p for p in packets if (p[0], p[1]) == (ROBOT_ADDRESS, WORKSTATION_ADDRESS)]
    to_robot = [p for p in packets if (p[0], p[1]) == (WORKSTATION_ADDRESS, ROBOT_ADDRESS)]
    assert to_ws and to_robot, f"RTPS on the veth: {len(to_ws)} robot->workstation, {len(to_robot)} back"
    states = _topic_payloads(bags[0], "/joint_states")
    assert len(states) > 1000
    assert sum(len(p[2]) for p in to_ws) >= sum(len(data) for _, data in states)
    # ... and nothing of it on the machine's own interfaces (loopback included).
    for cap in machine:
        assert _pcap_count(cap.out) == 0, f"RTPS packets of domain {ros_domain_id} on the machine's {cap.interface}"


def _log_times(text: str, pattern: str) -> list:
    """Wall times [s since the epoch] of the ROS log lines matching ``pattern``."""
    return [float(m.group(1)) for m in re.finditer(r"\[(\d+\.\d+)\] \[[^\]]+\]: [^\n]*" + pattern, text)]


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_link_down_brakes_then_the_stack_resumes(on_hosts, tmp_path):
    hosts, group = on_hosts
    bag = tmp_path / "link.mcap"
    nodes = {n.name: n for n in load_launch(stack_launch_file(), {
        "mode": "realtime", "bag": str(bag), "start_subscribers": "3"})}
    # The controller on the workstation: the link is inside the loop, so losing it must brake.
    placement = {"cea_arm_recorder": TwoHosts.WORKSTATION, "cea_arm_controller": TwoHosts.WORKSTATION,
                 "cea_arm_planner": TwoHosts.WORKSTATION, "cea_arm_sim": TwoHosts.ROBOT}
    # Gains of a 4x lower bandwidth (same damping): over the veth a loaded 2-core machine lets
    # the remote controller answer a fraction of the 1 kHz states (8 % in one run), and the
    # gains designed for answering every period then go unstable; what is tested here is the
    # braking and the resumption, not the tracking.
    kp, kd = designed_gains("pd_gravity")
    softer = ["-p", f"kp:={(kp / 16).tolist()}", "-p", f"kd:={(kd / 4).tolist()}"]
    procs = {name: _run_on(hosts, group, host, nodes[name].package, nodes[name].executable,
                           nodes[name].ros_arguments() + (softer if name == "cea_arm_controller" else []), name)
             for name, host in placement.items()}
    probe_cmd = [*hosts.exec_prefix(TwoHosts.WORKSTATION), sys.executable, str(PROBE)]
    probe = group.start_command([*probe_cmd, "clock", "1.0"], name="probe_clock")
    assert probe.popen.wait(timeout=90) == 0, probe.log_text()

    t_down = time.time()
    hosts.set_link(False)
    time.sleep(2.0)
    hosts.set_link(True)
    t_up = time.time()
    sim_log = lambda: procs["cea_arm_sim"].log_text()  # noqa: E731
    deadline = time.monotonic() + 30
    while not [t for t in _log_times(sim_log(), "brakes released") if t > t_down]:
        assert time.monotonic() < deadline, f"the brakes were not released after the link came back:\n{sim_log()}"
        time.sleep(0.1)
    # Braked during the outage: engaged then, or still braked from before it (a loaded machine
    # can make the local side miss commands too).
    engaged, released = _log_times(sim_log(), "brakes engaged"), _log_times(sim_log(), "brakes released")
    before = max([t for t in engaged if t < t_down], default=None)
    still = before is not None and before > max([t for t in released if t < t_down], default=0.0)
    assert still or [t for t in engaged if t_down < t < t_up], \
        f"the simulator did not brake while the link was down:\n{sim_log()[-2000:]}"

    rep = load_report_scenario()
    goal = group.start_command([*probe_cmd, "goal", *map(repr, map(float, rep.q_df)), repr(float(rep.t_f))],
                               name="probe_goal")
    assert goal.popen.wait(timeout=90) == 0, goal.log_text()
    assert all(p.running for p in procs.values()), {n: p.popen.returncode for n, p in procs.items()}
    for name in ("cea_arm_recorder", "cea_arm_planner", "cea_arm_controller", "cea_arm_sim"):
        assert group.stop(procs[name], timeout=15) == 0, procs[name].log_text()[-2000:]

    # The recorder said what it lost, and it is the hole in the bag, one message per 1 ms period:
    # /clock (best effort) loses the outage; joint_states (reliable, RECORDED_HISTORY = 5 s of
    # writer history, longer than the 2 s outage) is repaired when the link returns.
    recorder_log = procs["cea_arm_recorder"].log_text()
    lost = re.search(r"messages published but never received: (.*)", recorder_log)
    assert lost, recorder_log[-2000:]
    counts = dict((t, int(n)) for t, n in re.findall(r"(\S+) (\d+)", lost.group(1)))

    def holes(topic, stamp_of):
        t = np.array([(lambda st: st.sec + st.nanosec * 1e-9)(stamp_of(d)) for _, d in _topic_payloads(bag, topic)])
        periods = np.rint(np.diff(t) / 1e-3).astype(int)
        assert np.all(periods >= 1), f"{topic} stamps repeat or go back"
        return int(np.sum(periods - 1)), int(periods.max())

    state_holes, _ = holes("/joint_states", lambda d: deserialize_message(d, JointState).header.stamp)
    assert counts.get("/joint_states", 0) == state_holes, (counts, state_holes)
    clock_holes, clock_gap = holes("/clock", lambda d: deserialize_message(d, Clock).clock)
    assert counts.get("/clock", 0) == clock_holes, (counts, clock_holes)
    # The outage is in it: 2 s of wall time, many periods even when a loaded machine slows the
    # realtime simulator (0.2 s: 1/10 of the pace).
    assert clock_gap > 200, f"largest hole in /clock: {clock_gap} periods"

    # The new goal, planned and tracked after the outage, was reached.
    msg = deserialize_message(_topic_payloads(bag, "/joint_states")[-1][1], JointState)
    assert np.abs(np.array(msg.position) - rep.q_df).max() < 1e-3, msg.position
