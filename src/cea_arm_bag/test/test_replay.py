"""Replay: a bag's joint_states come back on the topic, same count, same order, original timing."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from bag_helpers import write_run  # noqa: E402

from cea_arm_bag import BagReader  # noqa: E402
from cea_arm_ros.diagnostics import status_values  # noqa: E402
from cea_arm_ros.testing import diagnostics_of  # noqa: E402

pytestmark = pytest.mark.slow


# Timing on 2 shared cores: a fresh-clone run on a host stealing about 8 % of the CPU put the
# median arrival 1.28 ms off; a rerun keeps the check meaningful without hiding a real failure
# (a replay that paces wrongly, or loses or reorders a message, fails every run).
@pytest.mark.flaky(reruns=2)
def test_replay_reproduces_joint_states(processes, ros_node, tmp_path):
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos
    from cea_arm_ros.messages import to_ns

    bag_path = tmp_path / "run.mcap"
    n = write_run(bag_path, 600)
    with BagReader(bag_path) as bag:
        recorded = [(t, m.position[0]) for t, m in bag.deserialized("/joint_states")]
    got, clocks = [], []
    ros_node.node.create_subscription(JointState, "/joint_states",
                                      lambda m, info: got.append((info["received_timestamp"] * 1e-9, m.position[0])),
                                      qos.with_depth(qos.JOINT_STATES, 2000))
    ros_node.node.create_subscription(Clock, "/clock", lambda m: clocks.append(to_ns(m.clock)),
                                      qos.with_depth(qos.CLOCK, 100))
    proc = processes.start("cea_arm_bag", "replay", [bag_path, "--ros-args", "-p", "start_delay:=0.5", "-p", "wait_for:=[/joint_states]"])
    assert ros_node.spin_until(lambda: len(got) >= n or not proc.running, timeout=60), proc.log_text()
    ros_node.spin(0.3)
    assert len(got) == n, proc.log_text()
    assert [p for _t, p in got] == [p for _t, p in recorded]
    expected = (np.array([t for t, _p in recorded]) - recorded[0][0]) * 1e-9
    arrival = np.array([t for t, _p in got]) - got[0][0]
    lag = arrival - expected
    lag -= np.median(lag)
    # Within one period (1 ms) for the typical message; a loaded 2-core machine delays some more.
    assert np.median(np.abs(lag)) < 1e-3, f"timing off: median {np.median(np.abs(lag)) * 1e3:.2f} ms"
    assert np.percentile(np.abs(lag), 90) < 10e-3, f"timing off: p90 {np.percentile(np.abs(lag), 90) * 1e3:.2f} ms"
    assert abs(arrival[-1] - expected[-1]) < 0.05
    assert clocks and clocks[-1] == recorded[-1][0]
    assert proc.popen.wait(timeout=30) == 0


def test_replay_rate_and_offset(processes, ros_node, tmp_path):
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos

    bag_path = tmp_path / "run.mcap"
    write_run(bag_path, 400)
    got = []
    ros_node.node.create_subscription(JointState, "/joint_states", lambda m, info: got.append((info["received_timestamp"] * 1e-9, m.header.stamp.nanosec)),
                                      qos.with_depth(qos.JOINT_STATES, 2000))
    proc = processes.start("cea_arm_bag", "replay", [bag_path, "--ros-args", "-p", "start_delay:=0.5", "-p", "wait_for:=[/joint_states]",
                                                     "-p", "rate:=2.0", "-p", "start_offset:=0.1",
                                                     "-p", "topics:=[/joint_states]"])
    ros_node.spin_until(lambda: not proc.running, timeout=60)
    ros_node.spin(0.5)
    assert proc.popen.wait(timeout=5) == 0, proc.log_text()
    stamps_ms = [ns // 1_000_000 for _t, ns in got]
    # 0.1 s of bag time skipped; the very first messages may race the reliable match (count in test 1).
    assert min(stamps_ms) >= 100 and stamps_ms[-1] == 399 and len(got) >= 250
    span_bag = (stamps_ms[-1] - stamps_ms[0]) * 1e-3
    assert abs((got[-1][0] - got[0][0]) - span_bag / 2) < 0.03  # rate 2


def test_replay_bad_input(processes, tmp_path):
    for args, text in (([tmp_path / "missing.mcap"], "no such file"), ([], "usage")):
        proc = processes.start("cea_arm_bag", "replay", args, name=f"replay{len(args)}")
        assert proc.popen.wait(timeout=30) != 0
        assert text in proc.log_text() and "Traceback" not in proc.log_text()
    bag_path = tmp_path / "run.mcap"
    write_run(bag_path, 10)
    proc = processes.start("cea_arm_bag", "replay", [bag_path, "--ros-args", "-p", "rate:=-1.0"], name="replay_rate")
    assert proc.popen.wait(timeout=30) != 0 and "rate" in proc.log_text()


def test_diagnostics_progress_counts_and_the_lag_threshold(processes, ros_node, tmp_path):
    """/diagnostics: messages per topic and in all equal the bag's, the position goes up to the bag's end
    (fraction done 1, finished, in the last status sent before exiting); a lag threshold set below any
    real delay makes the statuses of a replay WARN, naming the lag."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from sensor_msgs.msg import JointState

    from cea_arm_ros import qos
    from cea_arm_ros.diagnostics import level_of

    bag_path = tmp_path / "run.mcap"
    write_run(bag_path, 1500)
    with BagReader(bag_path) as bag:
        counts = {t: info.message_count for t, info in bag.topics.items() if t != "/clock"}
        duration = bag.duration_ns * 1e-9
    ros_node.node.create_subscription(JointState, "/joint_states", lambda m: None, qos.with_depth(qos.JOINT_STATES, 2000))
    statuses = diagnostics_of(ros_node, "/cea_arm_replay: replay")
    args = ["--ros-args", "-p", "wait_for:=[/joint_states]", "-p", "diagnostics.period:=0.2"]
    proc = processes.start("cea_arm_bag", "replay", [bag_path, *args])
    assert ros_node.spin_until(lambda: not proc.running, timeout=60), proc.log_text()
    assert proc.popen.wait(timeout=5) == 0, proc.log_text()
    ros_node.spin(0.3)
    assert statuses, proc.log_text()
    last = status_values(statuses[-1])
    assert last["finished"] == "true" and last["passes"] == "1" and last["rate"] == "1", last
    assert {t: int(last[f"messages.{t}"]) for t in counts} == counts
    assert int(last["messages"]) == sum(counts.values())
    assert float(last["fraction_done"]) == 1.0 and float(last["bag_duration"]) == pytest.approx(duration, abs=1e-6)
    assert float(last["bag_time"]) == pytest.approx(duration, abs=1e-6)
    fractions = [float(status_values(s)["fraction_done"]) for s in statuses]
    assert fractions == sorted(fractions) and any(0.0 < f < 1.0 for f in fractions), fractions
    for s in statuses:
        assert s.level == level_of(float(status_values(s)["lag"]), 0.1, 1.0), (s.level, s.message)

    statuses.clear()
    proc = processes.start("cea_arm_bag", "replay", [bag_path, *args, "-p", "rate:=2.0", "-p", "diagnostics.lag.warn:=1e-6"],
                           name="replay_lag")
    assert ros_node.spin_until(lambda: not proc.running, timeout=60), proc.log_text()
    assert proc.popen.wait(timeout=5) == 0, proc.log_text()
    ros_node.spin(0.3)
    playing = [s for s in statuses if float(status_values(s)["lag"]) > 0]
    assert playing and status_values(statuses[-1])["rate"] == "2", [status_values(s) for s in statuses]
    assert all(s.level == DiagnosticStatus.WARN and s.message.startswith("lag ") for s in playing), \
        [s.message for s in playing]

    statuses.clear()                        # a period longer than the replay: only the last status comes
    proc = processes.start("cea_arm_bag", "replay", [bag_path, *args, "-p", "diagnostics.period:=30.0"],
                           name="replay_last")
    assert ros_node.spin_until(lambda: not proc.running, timeout=60), proc.log_text()
    assert proc.popen.wait(timeout=5) == 0, proc.log_text()
    ros_node.spin(0.3)
    assert len(statuses) == 1 and status_values(statuses[0])["finished"] == "true", [status_values(s) for s in statuses]
