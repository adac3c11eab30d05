"""Helpers of the system tests: start the stack, wait for nodes, read bags with ``rosbags``,
provide the genuine ROS 2 launch (``genuine_launch``).

The workspace's root conftest.py already provides ``ros_domain_id``, ``ros_env``,
``processes`` and ``ros_node`` (cea_arm_ros.testing); these fixtures build on them.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory

from cea_arm_ros.controller_names import trajectory_reader
from cea_arm_ros.netns import TwoHosts, unavailable_reason
from cea_arm_ros.processes import ros_environment
from cea_arm_ros.testing import process_group

JOINTS = [f"joint{k}" for k in range(1, 7)]


def stamp_s(header) -> float:
    """A header's stamp [s]."""
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def duration_s(d) -> float:
    """A builtin_interfaces Duration [s] (rosbags or rclpy message)."""
    return d.sec + 1e-9 * d.nanosec


def read_bag_rosbags(path: Path) -> dict:
    """Every message of an MCAP bag, deserialised by ``rosbags`` (independent of the project's reader).

    Returns {topic: [(log_time_ns, message), ...]} in log-time order.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict = {}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, reader.deserialize(raw, conn.msgtype)))
    return out


def joint_rows(messages, field: str = "position") -> tuple[np.ndarray, np.ndarray]:
    """(stamps (N,) [s], values (N, 6)) of JointState-like messages, in joint1..joint6 order."""
    t, rows = [], []
    for _, msg in messages:
        index = {n: k for k, n in enumerate(msg.name)}
        values = getattr(msg, field)
        rows.append([values[index[n]] for n in JOINTS])
        t.append(stamp_s(msg.header))
    order = np.argsort(t, kind="stable")
    return np.asarray(t)[order], np.asarray(rows, dtype=float).reshape(-1, 6)[order]


def node_names(probe) -> set:
    """Fully qualified names of the nodes in the probe's ROS graph."""
    return {(ns.rstrip("/") + "/" + n) for n, ns in probe.node.get_node_names_and_namespaces()}


def wait_nodes(probe, names, timeout: float, processes=None) -> None:
    """Spin until every fully qualified node name in ``names`` is in the graph (assert on timeout)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if set(names) <= node_names(probe):
            return
        if processes is not None:
            dead = [p.name for p in processes.processes if not p.running]
            assert not dead, f"processes exited early: {dead}"
        probe.spin(0.1)
    assert set(names) <= node_names(probe), f"nodes {set(names) - node_names(probe)} never came up"


def wait_pipeline(probe, ns: str = "", timeout: float = 60.0) -> None:
    """Spin until the graph shows the goal -> plan -> command chain of arm ``ns`` subscribed
    (planner on joint_goal and joint_states; the planner's action client on the controller's
    follow_joint_trajectory, or with command_interface topic the controller's intake node on
    joint_trajectory), then 0.5 s more for the matching between the nodes themselves (volatile
    topics drop a message published before its subscriber matched)."""
    want = {f"{ns}/joint_goal": "cea_arm_planner", f"{ns}/joint_states": "cea_arm_planner"}
    status = f"{ns}/cea_arm_controller/follow_joint_trajectory/_action/status"

    def readers(topic):
        return {i.node_name for i in probe.node.get_subscriptions_info_by_topic(topic)}

    def writers(topic):
        return {i.node_name for i in probe.node.get_publishers_info_by_topic(topic)}

    def ready():
        # The controller serves its action from its intake node (or from its own).
        servers = {trajectory_reader(), "cea_arm_controller"} & writers(status)
        action = "cea_arm_planner" in readers(status) and bool(servers)
        topic = ("cea_arm_planner" in writers(f"{ns}/joint_trajectory")
                 and trajectory_reader() in readers(f"{ns}/joint_trajectory"))
        return (action or topic) and all(node in readers(topic) for topic, node in want.items())

    assert probe.spin_until(ready, timeout), f"pipeline of '{ns or '/'}' not subscribed: {want}"
    probe.spin(0.5)


def wait_recording(probe, topics, timeout: float = 60.0) -> None:
    """Spin until the graph shows the recorder (``cea_arm_recorder``) subscribed to every topic
    of ``topics``, then 0.5 s more for the matching (what it records starts there)."""
    def ready():
        return all("cea_arm_recorder" in {i.node_name for i in probe.node.get_subscriptions_info_by_topic(t)}
                   for t in topics)

    assert probe.spin_until(ready, timeout), f"the recorder never subscribed to all of {list(topics)}"
    probe.spin(0.5)


def start_stack(processes, ns: str | None = None, mode: str = "lockstep", sim_args=(), clock: str | None = None,
                with_planner: bool = True, planner_args=(), command_interface: str = "action"):
    """Start sim, controller and (optionally) planner, each its own process, in namespace ``ns``.

    ``clock``: remap the simulator's ``/clock`` (and the planner's) to this topic, so that
    several simulated arms do not share one global clock. The planner sends its plans as
    ``command_interface`` says: goals of the controller's action (the default, as in the stack:
    config/stack.yaml) or ``topic`` (joint_trajectory); either way each plan the controller took
    is on ``planned_trajectory``.
    """
    common = ["--ros-args"]
    if ns:
        common += ["-r", f"__ns:={ns}"]
    remap = ["-r", f"/clock:={clock}"] if clock else []
    tag = (ns or "").strip("/").replace("/", "_")
    name = (lambda exe: f"{exe}_{tag}" if tag else exe)
    procs = {
        "controller": processes.start("cea_arm_control", "controller", common, name=name("controller")),
    }
    if with_planner:
        procs["planner"] = processes.start("cea_arm_planner", "planner",
                                           common + ["-p", "use_sim_time:=true",
                                                    "-p", f"command_interface:={command_interface}",
                                                    *planner_args] + remap,
                                           name=name("planner"))
    procs["sim"] = processes.start("cea_arm_sim", "sim", common + ["-p", f"mode:={mode}", *sim_args] + remap,
                                   name=name("sim"))
    return procs


#: Fast DDS over UDPv4 only, 4 MiB socket buffers (the two hosts' profile, doc/two_hosts.md).
UDP_PROFILE = "config/fastdds_udp.xml"


@pytest.fixture
def two_hosts():
    reason = unavailable_reason()
    if reason is not None:
        pytest.skip(f"two hosts need network namespaces: {reason}")
    with TwoHosts() as hosts:
        yield hosts
    assert not hosts.exists(), f"namespaces {hosts.namespaces} left behind"


@pytest.fixture
def hosts_env(ros_domain_id):
    """The environment of every process on the two hosts: discovery over the subnet, and the
    shipped Fast DDS profile (UDPv4 only, 4 MiB socket buffers: config/fastdds_udp.xml)."""
    env = ros_environment(ros_domain_id, discovery_range="SUBNET")
    for name in ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY", "FASTDDS_BUILTIN_TRANSPORTS",
                 "FASTDDS_DEFAULT_PROFILES_FILE", "RMW_IMPLEMENTATION"):
        env.pop(name, None)
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(Path(get_package_share_directory("cea_arm_bringup")) / UDP_PROFILE)
    return env


@pytest.fixture
def on_hosts(two_hosts, hosts_env, tmp_path, request):
    """(hosts, group): a ProcessGroup whose processes end before the namespaces go."""
    with process_group(hosts_env, tmp_path / "logs", request) as group:
        yield two_hosts, group


@pytest.fixture
def sysh():
    """The helpers above, for the test modules (importlib import mode: no conftest imports)."""
    import types

    return types.SimpleNamespace(
        JOINTS=JOINTS, stamp_s=stamp_s, duration_s=duration_s, read_bag=read_bag_rosbags,
        joint_rows=joint_rows, node_names=node_names, wait_nodes=wait_nodes, start_stack=start_stack,
        wait_pipeline=wait_pipeline, wait_recording=wait_recording)


#: RTPS over UDP: DDS's well-known ports start at 7400.
RTPS_FILTER = "udp and portrange 7400-7999"


def _interfaces_up() -> list:
    """The machine's non-loopback interfaces that are up (/sys/class/net): an interface that is
    down carries no traffic at all (and tcpdump cannot open it)."""
    root = "/sys/class/net"
    names = sorted(os.listdir(root)) if os.path.isdir(root) else []

    def up(name):
        try:
            with open(os.path.join(root, name, "operstate")) as fh:
                return fh.read().strip() != "down"
        except OSError:
            return True

    return [n for n in names if n != "lo" and up(n)]


class OffMachineCapture:
    """tcpdump of RTPS on every non-loopback interface, from ``start`` to ``packets``.

    ``skip_reason`` says why nothing can be captured (no tcpdump, no interface, no right to
    capture). ``demos`` counts the demo runs made while it captured (test_demo adds to it), so
    test_no_network judges those instead of running a demo of its own.
    """

    def __init__(self, folder: Path):
        self.folder, self.captures, self.demos, self.skip_reason = folder, [], 0, None

    def start(self) -> None:
        tcpdump = shutil.which("tcpdump")
        interfaces = _interfaces_up()
        if tcpdump is None:
            self.skip_reason = "tcpdump is not installed: cannot capture traffic (install it to run this check)"
            return
        if not interfaces:
            self.skip_reason = "no non-loopback network interface on this machine: nothing can leave it"
            return
        self.tcpdump = tcpdump
        for name in interfaces:
            out = self.folder / f"{name}.pcap"
            proc = subprocess.Popen([tcpdump, "-i", name, "-n", "-U", "-w", str(out), RTPS_FILTER],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            self.captures.append((name, out, proc))
        time.sleep(1.0)
        for name, _, proc in self.captures:
            if proc.poll() is not None:
                err = proc.stderr.read().decode(errors="replace")
                self.stop()
                self.skip_reason = f"tcpdump cannot capture on {name} (needs CAP_NET_RAW): {err.strip()[:200]}"
                return

    def stop(self) -> None:
        for _, _, proc in self.captures:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=10)

    def packets(self) -> dict:
        """{interface: [packet lines]} captured so far (the captures are stopped first)."""
        self.stop()
        out = {}
        for name, path, _ in self.captures:
            read = subprocess.run([self.tcpdump, "-n", "-r", str(path)], capture_output=True, text=True,
                                  timeout=60)
            out[name] = [line for line in read.stdout.splitlines() if line.strip()]
        return out


@pytest.fixture(scope="session")
def off_machine_capture(tmp_path_factory):
    """An ``OffMachineCapture`` running from the first system test that asks for it to the end."""
    capture = OffMachineCapture(tmp_path_factory.mktemp("off_machine_capture"))
    capture.start()
    try:
        yield capture
    finally:
        capture.stop()


# --- The genuine ROS 2 launch (launch, launch_xml, launch_yaml, launch_ros), for running
# the stack's launch file as `ros2 launch` does (test_launch_genuine.py).

#: Names the folder holding the genuine launch packages' sources (one folder per package).
GENUINE_LAUNCH_ENV = "CEA_ARM_ROS2_LAUNCH"
GENUINE_LAUNCH_PACKAGES = ("launch", "launch_xml", "launch_yaml", "launch_ros")
#: Runs a launch file with the genuine launch (its own process, as `ros2 launch` runs).
LAUNCH_RUNNER = Path(__file__).with_name("run_launch_file.py")
#: Test-only modules put on the path where the ROS package they stand for is missing.
STANDINS = Path(__file__).with_name("standins")
REPO = Path(__file__).resolve().parents[2]


def genuine_launch_source() -> Path | None:
    """The folder of the genuine launch packages' sources: ``$CEA_ARM_ROS2_LAUNCH``, else the
    ``ros2_launch`` folder of the ``shared`` folder beside the repository (CI's layout); None
    when neither holds them."""
    named = os.environ.get(GENUINE_LAUNCH_ENV)
    folder = Path(named) if named else REPO.parent / "shared" / "ros2_launch"
    if all((folder / pkg / "setup.py").is_file() for pkg in GENUINE_LAUNCH_PACKAGES):
        return folder
    if named:
        pytest.fail(f"{GENUINE_LAUNCH_ENV}={named}: no {', '.join(GENUINE_LAUNCH_PACKAGES)} package folders there")
    return None


def _tree_digest(folders) -> str:
    import hashlib

    digest = hashlib.sha256(f"{sys.version_info[:2]}".encode())
    for folder in folders:
        for path in sorted(p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            digest.update(str(path.relative_to(folder.parent)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def install_genuine_launch(source: Path) -> Path:
    """The prefix where the packages of ``source`` are installed, installing them on first use.

    ``pip install --no-deps --no-build-isolation --no-index --target`` (their entry points
    registered, their ``share/`` an ament prefix) into ``build/genuine_launch/<digest of the
    sources>``, from a writable copy (pip builds in the source tree; CI's folder is read-only).
    A lock file keeps concurrent test runs from installing it twice.
    """
    import fcntl
    import tempfile

    folders = [source / pkg for pkg in GENUINE_LAUNCH_PACKAGES]
    cache = REPO / "build" / "genuine_launch"
    cache.mkdir(parents=True, exist_ok=True)
    prefix = cache / _tree_digest(folders)
    with open(cache / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if prefix.is_dir():
            return prefix
        with tempfile.TemporaryDirectory(dir=cache) as work:
            copies = []
            for folder in folders:
                copy = Path(work) / "src" / folder.name
                shutil.copytree(folder, copy, copy_function=shutil.copyfile,
                                ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info"))
                for sub, _, _ in os.walk(copy):
                    os.chmod(sub, 0o755)
                copies.append(str(copy))
            target = Path(work) / "prefix"
            done = subprocess.run(
                [sys.executable, "-m", "pip", "install", "--disable-pip-version-check", "--no-deps",
                 "--no-build-isolation", "--no-index", "--quiet", "--target", str(target), *copies],
                capture_output=True, text=True, timeout=300)
            if done.returncode != 0:
                pytest.fail(f"installing the genuine launch packages from {source} failed "
                            f"(exit {done.returncode}):\n{done.stderr[-3000:]}")
            target.rename(prefix)
    return prefix


@pytest.fixture(scope="session")
def genuine_launch():
    """{variable: value} to add to a process's environment so that it runs the genuine launch
    (``python run_launch_file.py FILE name:=value...``). A ROS 2 install's packages are used
    as installed; elsewhere those of ``genuine_launch_source()``, installed for the tests.
    Skips, saying why, where neither exists."""
    import importlib.util

    def importable(module):
        return importlib.util.find_spec(module) is not None

    env = {}
    if not all(importable(pkg) for pkg in GENUINE_LAUNCH_PACKAGES):
        source = genuine_launch_source()
        if source is None:
            pytest.skip(f"the genuine ROS 2 launch packages ({', '.join(GENUINE_LAUNCH_PACKAGES)}) are not "
                        f"installed, and no folder of their sources was found (set {GENUINE_LAUNCH_ENV})")
        missing = [m for m in ("osrf_pycommon", "lark", "yaml", "wheel") if not importable(m)]
        if missing:
            pytest.fail(f"the genuine launch packages need {', '.join(missing)}: "
                        "scripts/setup.sh --test installs them (requirements-test.txt)")
        prefix = install_genuine_launch(source)
        env["AMENT_PREFIX_PATH"] = os.pathsep.join(filter(None, [str(prefix), os.environ.get("AMENT_PREFIX_PATH")]))
        paths = [str(prefix)]
    else:
        paths = []
    if not importable("composition_interfaces"):
        paths.append(str(STANDINS))
    if paths:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [*paths, os.environ.get("PYTHONPATH")]))
    return env
