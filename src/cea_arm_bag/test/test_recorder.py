"""The recorder as a process: round trip through two readers, SIGINT, SIGKILL + recover, refusals."""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from bag_helpers import JOINTS, run_bag  # noqa: E402

from cea_arm_ros.messages import time_from_ns  # noqa: E402
from cea_arm_ros.diagnostics import status_values  # noqa: E402
from cea_arm_ros.testing import diagnostics_of  # noqa: E402

pytestmark = pytest.mark.slow


def _publish(ros_node, pub, n: int, period: float = 1e-3) -> None:
    """Publish ``n`` JointStates at ``1/period`` Hz (position[0] = index)."""
    from sensor_msgs.msg import JointState

    start = time.monotonic()
    for i in range(n):
        msg = JointState(name=JOINTS, position=[float(i)] * 6, velocity=[0.5] * 6, effort=[1.0] * 6)
        msg.header.stamp = time_from_ns(i * 1_000_000)
        pub.publish(msg)
        while time.monotonic() < start + (i + 1) * period:
            pass


def _start_recorder(processes, ros_node, output: Path, extra=()):
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos

    pub = ros_node.node.create_publisher(JointState, "joint_states", qos.JOINT_STATES)
    proc = processes.start("cea_arm_bag", "recorder", ["--ros-args", "-p", f"output:={output}", *extra])
    ok = ros_node.spin_until(lambda: ros_node.node.get_subscriptions_info_by_topic("/joint_states")
                             and pub.get_subscription_count() > 0, timeout=30)
    assert ok, "recorder never subscribed to /joint_states\n" + proc.log_text()
    return proc, pub


def test_round_trip_and_sigint_gives_valid_file(processes, ros_node, tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    out = tmp_path / "run.mcap"
    proc, pub = _start_recorder(processes, ros_node, out)
    n = 2000
    _publish(ros_node, pub, n)
    time.sleep(1.0)
    os.killpg(proc.popen.pid, signal.SIGINT)
    assert proc.popen.wait(timeout=30) == 0, proc.log_text()
    with open(out, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        got = [m for _s, ch, m in reader.iter_messages(topics=["/joint_states"])]
    assert len(got) == n
    assert all(m.log_time > 0 and m.publish_time > 0 for m in got)
    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == "/joint_states"]
        positions = [reader.deserialize(raw, c.msgtype).position[0] for c, _t, raw in reader.messages(conns)]
    assert positions == [float(i) for i in range(n)]
    res = run_bag("info", out)
    assert res.returncode == 0 and f"Count: {n}" in res.stdout


@pytest.mark.parametrize("writer", ["TRACKING_ERROR_WRITER", "volatile"])
def test_messages_published_before_the_recorder_matched_are_recorded(processes, ros_node, tmp_path, writer):
    """A 1 kHz stream's writer (transient local, RECORDED_HISTORY): what it published before
    the recorder's reader matched is in the bag too, every sequence number from 1. A volatile
    writer keeps nothing for a late reader: the recorder says how many it never saw."""
    from mcap.reader import make_reader
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos

    profile = qos.TRACKING_ERROR_WRITER if writer != "volatile" else qos.with_depth(qos.TRACKING_ERROR, 5000)
    pub = ros_node.node.create_publisher(JointState, "tracking_error", profile)
    before, after = 300, 200
    _publish(ros_node, pub, before)
    out = tmp_path / "late.mcap"
    proc = processes.start("cea_arm_bag", "recorder", ["--ros-args", "-p", f"output:={out}"])
    assert ros_node.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30), proc.log_text()
    _publish(ros_node, pub, after)
    time.sleep(1.0)
    os.killpg(proc.popen.pid, signal.SIGINT)
    assert proc.popen.wait(timeout=30) == 0, proc.log_text()
    with open(out, "rb") as fh:
        got = sorted(m.sequence for _s, _c, m in make_reader(fh).iter_messages(topics=["/tracking_error"]))
    log = proc.log_text()
    assert "published but never received" not in log, log[-2000:]
    if writer == "volatile":
        assert got == list(range(before + 1, before + after + 1)), (len(got), got[:3])
        assert "published before the first message it received from their writer" in log and \
            f"/tracking_error {before}" in log, log[-2000:]
    else:
        assert got == list(range(1, before + after + 1)), (len(got), got[:3])
        assert "published before the first message" not in log, log[-2000:]


def test_sigkill_then_recover_keeps_flushed_chunks(processes, ros_node, tmp_path):
    out = tmp_path / "killed.mcap"
    proc, pub = _start_recorder(processes, ros_node, out, ["-p", "flush_period:=0.5"])
    n = 3000
    _publish(ros_node, pub, n)
    time.sleep(1.5)  # more than the flush period: every chunk is on disk
    os.killpg(proc.popen.pid, signal.SIGKILL)
    proc.popen.wait(timeout=10)
    res = run_bag("info", out)  # no summary: the file was cut
    assert res.returncode == 2 and "truncated" in res.stderr and "run `bag recover`" in res.stderr, res.stderr
    res = run_bag("recover", out, "-o", tmp_path / "fixed.mcap")
    assert res.returncode == 0, res.stderr
    res = run_bag("info", tmp_path / "fixed.mcap")
    line = next(x for x in res.stdout.splitlines() if "/joint_states" in x)
    assert f"Count: {n} " in line


def test_refuses_existing_output_and_bad_parameters(processes, tmp_path):
    existing = tmp_path / "exists.mcap"
    existing.write_bytes(b"precious")
    proc = processes.start("cea_arm_bag", "recorder", ["--ros-args", "-p", f"output:={existing}"], name="rec1")
    assert proc.popen.wait(timeout=30) == 1
    assert "refusing to overwrite" in proc.log_text() and "Traceback" not in proc.log_text()
    assert existing.read_bytes() == b"precious"
    proc = processes.start("cea_arm_bag", "recorder", ["--ros-args", "-p", f"output:={tmp_path / 'a.mcap'}",
                                                       "-p", "compression:=rar"], name="rec2")
    assert proc.popen.wait(timeout=30) == 1
    assert "compression" in proc.log_text() and "Traceback" not in proc.log_text()
    lines = proc.log_text().strip().splitlines()
    assert len(lines) == 1 and "invalid parameter compression: must be one of ['lz4', 'none', 'zstd'], got 'rar'" \
        in lines[0], lines


def _read_times(path: Path, topic: str) -> list:
    """(log_time, publish_time, data) of every message of ``topic`` [ns]."""
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return [(m.log_time, m.publish_time, m.data) for _s, _c, m in make_reader(fh).iter_messages(topics=[topic])]


def test_log_time_under_use_sim_time_is_the_newest_clock_received_before(processes, ros_node, tmp_path):
    """Interleaved /clock and joint_states: each state is logged at the /clock value sent just before it."""
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos

    out = tmp_path / "simtime.mcap"
    clock_pub = ros_node.node.create_publisher(Clock, "/clock", qos.CLOCK)
    proc, pub = _start_recorder(processes, ros_node, out, ["-p", "use_sim_time:=true"])
    assert ros_node.spin_until(lambda: clock_pub.get_subscription_count() > 0, timeout=30), proc.log_text()
    time.sleep(1.0)  # the recorder's graph scan (0.5 s) has found /clock too
    n, base = 300, 7 * 10**9 + 123
    for i in range(n):
        t = base + i * 1_000_000
        clock_pub.publish(Clock(clock=time_from_ns(t)))
        time.sleep(0.0005)
        msg = JointState(name=JOINTS, position=[float(i)] * 6, velocity=[0.0] * 6, effort=[0.0] * 6)
        pub.publish(msg)
        time.sleep(0.0005)
    time.sleep(0.5)
    os.killpg(proc.popen.pid, signal.SIGINT)
    assert proc.popen.wait(timeout=30) == 0, proc.log_text()
    states = _read_times(out, "/joint_states")
    assert len(states) == n
    # The newest /clock *received* before each state: the one sent just before it, unless a
    # loaded machine delivered that (best effort) /clock after the (reliable) state, 0.5 ms
    # apart on two topics; then an earlier one, never a later one.
    exact = 0
    previous = base
    for i, (log_time, _pub, data) in enumerate(states):
        assert deserialize_message(data, JointState).position[0] == float(i)
        sent_after = base + i * 1_000_000
        assert base <= log_time <= sent_after and (log_time - base) % 1_000_000 == 0, \
            f"state {i}: logged at {log_time}, sent after clock {sent_after}"
        assert log_time >= previous, f"state {i}: log time went back from {previous} to {log_time}"
        previous = log_time
        exact += log_time == sent_after
    assert exact >= 0.9 * n, f"only {exact} of {n} states logged at the clock sent just before them"
    clocks = _read_times(out, "/clock")
    assert clocks, "/clock was not recorded"
    for log_time, _pub, data in clocks:
        stamp = deserialize_message(data, Clock).clock
        assert log_time == stamp.sec * 10**9 + stamp.nanosec


def test_log_time_without_sim_time_is_the_reception_time(processes, ros_node, tmp_path):
    """System clock: each message is logged when it was received, after the sender's source timestamp."""
    import numpy as np

    out = tmp_path / "walltime.mcap"
    proc, pub = _start_recorder(processes, ros_node, out)
    before = time.time_ns()
    _publish(ros_node, pub, 500)
    after = time.time_ns()
    time.sleep(0.5)
    os.killpg(proc.popen.pid, signal.SIGINT)
    assert proc.popen.wait(timeout=30) == 0, proc.log_text()
    times = np.array([(log, publish) for log, publish, _ in _read_times(out, "/joint_states")], dtype=np.int64)
    assert len(times) == 500
    log, publish = times[:, 0], times[:, 1]
    assert before <= publish.min() and log.max() <= after + 10**9
    assert np.all(log >= publish), "a message logged before it was sent"
    assert np.median(log - publish) < 50_000_000, "log_time is not the reception time (median delay >= 50 ms)"
    assert np.all(np.diff(log) >= 0), "log times out of reception order"


def test_run_time_parameters_are_validated(processes, ros_node, tmp_path):
    """drain_period out of range and a use_sim_time change are refused with the reason; a good value is taken."""
    from rclpy.parameter_client import AsyncParameterClient

    proc, _pub = _start_recorder(processes, ros_node, tmp_path / "params.mcap", ["-p", "use_sim_time:=true"])
    client = AsyncParameterClient(ros_node.node, "cea_arm_recorder")
    assert ros_node.spin_until(client.services_are_ready, 30.0), "no parameter services"

    for name, value, words in (("drain_period", 0.0, "drain_period"), ("drain_period", 2.0, "drain_period"),
                               ("use_sim_time", False, "read at start-up")):
        result = ros_node.set_parameter(client, name, value)
        assert not result.successful and words in result.reason, (name, value, result.reason)
    assert ros_node.set_parameter(client, "drain_period", 0.02).successful
    future = client.describe_parameters(["drain_period"])
    assert ros_node.spin_until(future.done, 20.0) and future.result().descriptors[0].description
    assert proc.running, proc.log_text()


def test_messages_lost_while_the_recorder_was_stopped_are_reported(processes, ros_node, tmp_path):
    """SIGSTOP the recorder for 2 s of a 1 kHz stream: what its queues could not keep is
    reported (log warning, per topic), and recorded + reported-lost = published."""
    import re

    out = tmp_path / "stopped.mcap"
    diagnostics = diagnostics_of(ros_node, "/cea_arm_recorder: recording")
    proc, pub = _start_recorder(processes, ros_node, out)
    time.sleep(1.0)
    n = 4000
    start = time.monotonic()
    for i in range(n):
        from sensor_msgs.msg import JointState

        pub.publish(JointState(name=JOINTS, position=[float(i)] * 6, velocity=[0.0] * 6, effort=[0.0] * 6))
        if i == 500:
            os.kill(proc.popen.pid, signal.SIGSTOP)
        if i == 2500:
            os.kill(proc.popen.pid, signal.SIGCONT)
        while time.monotonic() < start + (i + 1) * 1e-3:
            pass
    from diagnostic_msgs.msg import DiagnosticStatus

    # /diagnostics: the period that saw the loss is WARN, saying how many (the total per topic).
    assert ros_node.spin_until(lambda: any(s.level == DiagnosticStatus.WARN for s in diagnostics), 10.0), \
        [s.message for s in diagnostics]
    warned = next(s for s in diagnostics if s.level == DiagnosticStatus.WARN)
    assert warned.message.startswith("lost +") and int(status_values(warned)["lost./joint_states"]) > 0
    os.killpg(proc.popen.pid, signal.SIGINT)
    assert proc.popen.wait(timeout=30) == 0, proc.log_text()
    recorded = len(_read_times(out, "/joint_states"))
    found = re.findall(r"messages published but never received: .*?/joint_states (\d+)", proc.log_text())
    lost = int(found[-1]) if found else 0
    assert lost > 0, "a 2 s stop at 1 kHz lost nothing: the test no longer exercises the loss report"
    assert recorded + lost == n, f"recorded {recorded} + reported lost {lost} != published {n}\n{proc.log_text()}"
    assert "published but never received (publication sequence numbers jumped)" in proc.log_text()


def test_diagnostics_count_messages_and_bytes_per_topic_and_watch_the_disk(processes, ros_node, tmp_path):
    """/diagnostics: messages, bytes and losses per topic equal what was sent; free disk in GB; a free-disk
    threshold above the free space makes it WARN (thresholds are parameters)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    diagnostics = diagnostics_of(ros_node, "/cea_arm_recorder: recording")
    out = tmp_path / "diag.mcap"
    proc, pub = _start_recorder(processes, ros_node, out, ["-p", "diagnostics.period:=0.2"])
    n = 500
    _publish(ros_node, pub, n)
    size = len(serialize_message(JointState(name=JOINTS, position=[0.0] * 6, velocity=[0.5] * 6, effort=[1.0] * 6)))

    def done():
        return [s for s in diagnostics if status_values(s).get("messages./joint_states") == str(n)]

    assert ros_node.spin_until(done, 20.0), [status_values(s) for s in diagnostics[-1:]]
    status = done()[-1]
    v = status_values(status)
    assert status.level == DiagnosticStatus.OK, status.message
    assert int(v["bytes./joint_states"]) == n * size  # every message has the same serialized size
    assert v["lost./joint_states"] == "0" and v["output"] == str(out)
    assert float(v["free_disk"]) > 0
    os.killpg(proc.popen.pid, signal.SIGINT)
    assert proc.popen.wait(timeout=30) == 0, proc.log_text()

    above = float(v["free_disk"]) * 10 + 1.0
    diagnostics.clear()
    proc, _pub = _start_recorder(processes, ros_node, tmp_path / "diag2.mcap",
                                 ["-p", "diagnostics.period:=0.2", "-p", f"diagnostics.free_disk.warn:={above}"])
    assert ros_node.spin_until(lambda: diagnostics, 20.0)
    assert diagnostics[-1].level == DiagnosticStatus.WARN and diagnostics[-1].message.startswith("free_disk")


def test_the_default_folder_is_the_one_created_when_missing(ros_node, tmp_path, monkeypatch):
    """./bags/ (the default output's folder) is created when missing; any other missing folder is
    refused, naming it (the recorder as a process: test_command_line.py of cea_arm_bringup)."""
    from cea_arm_bag.recorder import Recorder
    from rclpy.parameter import Parameter

    monkeypatch.chdir(tmp_path)
    rec = Recorder(context=ros_node.context)
    try:
        assert rec.writer.path.parent == Path("bags") and (tmp_path / "bags").is_dir()
    finally:
        rec.destroy_node()
    typo = tmp_path / "bagz" / "run.mcap"
    with pytest.raises(ValueError, match=f"output {typo}: no folder {typo.parent} \\(create it first"):
        Recorder(context=ros_node.context, parameter_overrides=[Parameter("output", value=str(typo))])
    assert not typo.parent.exists()
