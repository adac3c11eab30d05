"""The shared /diagnostics publisher and the throttled warning (cea_arm_ros.diagnostics)."""

from __future__ import annotations

import pytest

from cea_arm_ros import qos
from cea_arm_ros.diagnostics import (
    ERROR,
    OK,
    TOPIC,
    WARN,
    Diagnostics,
    Threshold,
    ThrottledLog,
    format_value,
    level_of,
    status_values,
    threshold_parameters,
)
from cea_arm_ros.parameters import ParameterError, ParameterSpec

THRESHOLDS = (Threshold("contacts", 1, 10, "new contacts per period"),
              Threshold("error", 0.05, 0.5, "the largest error [rad]"),
              Threshold("free_disk", 1.0, 0.1, "free disk [GB]", below=True))


def test_levels_from_thresholds_both_sides_and_off():
    assert level_of(0.0, 1, 10) == OK
    assert level_of(1.0, 1, 10) == WARN
    assert level_of(9.9, 1, 10) == WARN
    assert level_of(10.0, 1, 10) == ERROR
    assert level_of(50.0, 0, 10) == ERROR and level_of(5.0, 0, 10) == OK  # warn off
    assert level_of(50.0, 1, 0) == WARN  # error off
    assert level_of(2.0, 1.0, 0.1, below=True) == OK
    assert level_of(1.0, 1.0, 0.1, below=True) == WARN
    assert level_of(0.05, 1.0, 0.1, below=True) == ERROR
    assert level_of(float("nan"), 1, 10) == OK


def test_threshold_parameters_are_validated():
    spec = ParameterSpec(*threshold_parameters(THRESHOLDS))
    assert spec.check("diagnostics.contacts.warn", 3) == 3.0
    assert spec.check("diagnostics.free_disk.error", 0.5) == 0.5
    assert "at or below" in spec["diagnostics.free_disk.warn"].description
    for bad in (-1.0, float("inf")):
        with pytest.raises(ParameterError, match="diagnostics.error.warn: must be a finite number >= 0"):
            spec.check("diagnostics.error.warn", bad)
    with pytest.raises(ParameterError, match=r"diagnostics.period: must be in \[0.01, 60\]"):
        spec.check("diagnostics.period", 0.0)


def test_values_are_numbers_as_text():
    assert format_value(True) == "true" and format_value(False) == "false"
    assert format_value(12) == "12"
    assert float(format_value(0.1234567891)) == pytest.approx(0.1234567891, rel=5e-6)  # 6 significant digits
    assert format_value("lockstep") == "lockstep"


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_throttled_log_logs_once_per_period_per_kind_and_counts_every_call():
    lines, clock = [], _Clock()
    throttled = ThrottledLog(lines.append, 2.0, clock=clock)
    for k in range(100):  # 100 calls over 9.9 s: a line at 0, 2, 4, 6, 8 s
        clock.now = k * 0.1
        throttled("hard stop joint2", "joint2 hit its upper hard stop")
    throttled("refused", "bad names")
    assert throttled.counts == {"hard stop joint2": 100, "refused": 1}
    assert throttled.total == 101
    assert len(lines) == 6
    assert lines[0] == "joint2 hit its upper hard stop [1 so far]"
    assert lines[1] == "joint2 hit its upper hard stop [21 so far]"  # the 21st call, at 2.0 s
    assert lines[-1] == "bad names [1 so far]"  # another kind is not held back by the first


def _node(ros_node, name="diag_probe", namespace="/arm7", overrides=()):
    import rclpy
    from rclpy.parameter import Parameter

    return rclpy.create_node(name, namespace=namespace, context=ros_node.context, start_parameter_services=False,
                             parameter_overrides=[Parameter(n, value=v) for n, v in overrides])


def test_status_levels_change_at_the_thresholds_and_follow_parameter_sets(ros_node):
    from rclpy.parameter import Parameter

    node = _node(ros_node)
    try:
        spec = ParameterSpec(*threshold_parameters(THRESHOLDS))
        spec.declare(node, argv=[])
        state = {"contacts": 0, "error": 0.0, "free_disk": 50.0, "braked": False}

        def fill(status):
            status.add("mode", "lockstep")
            status.counter("contacts", state["contacts"], "contacts")
            status.add("max_error", state["error"], "error")
            status.add("free_disk", state["free_disk"], "free_disk")
            status.counters("refused", {"stale": 2, "names": 1})
            if state["braked"]:
                status.flag(ERROR, "brakes engaged")

        diag = Diagnostics(node, "test task", fill, THRESHOLDS)
        s = diag.status()
        assert s.name == "/arm7/diag_probe: test task" and s.hardware_id == "cea_arm"
        assert s.level == OK and s.message == "OK"
        assert status_values(s) == {"mode": "lockstep", "contacts": "0", "max_error": "0", "free_disk": "50",
                              "refused.names": "1", "refused.stale": "2", "refused": "3"}
        state["contacts"] = 3  # +3 since the previous status: WARN (>= 1)
        s = diag.status()
        assert s.level == WARN and "contacts +3 in the last period" in s.message
        s = diag.status()  # no new contact: OK again, the total stays
        assert s.level == OK and status_values(s)["contacts"] == "3"
        state["contacts"] = 20  # +17: ERROR
        assert diag.status().level == ERROR
        state["error"] = 0.06
        s = diag.status()
        assert s.level == WARN and s.message.startswith("max_error 0.06")
        assert node.set_parameters([Parameter("diagnostics.error.warn", value=0.1)])[0].successful
        assert diag.status().level == OK  # the new threshold applies at once
        state["free_disk"] = 0.05
        assert diag.status().level == ERROR
        state["free_disk"], state["braked"] = 50.0, True
        s = diag.status()
        assert s.level == ERROR and s.message == "brakes engaged"
        refused = node.set_parameters([Parameter("diagnostics.error.warn", value=-1.0)])[0]
        assert not refused.successful and "diagnostics.error.warn" in refused.reason
    finally:
        node.destroy_node()


def test_a_failing_fill_is_reported_as_an_error(ros_node):
    node = _node(ros_node, "diag_failing")
    try:
        ParameterSpec(*threshold_parameters(())).declare(node, argv=[])
        diag = Diagnostics(node, "broken", lambda status: 1 / 0)
        s = diag.status()
        assert s.level == ERROR and "ZeroDivisionError" in s.message
    finally:
        node.destroy_node()


def test_published_on_the_absolute_topic_at_the_period(ros_node):
    from diagnostic_msgs.msg import DiagnosticArray

    node = _node(ros_node, "diag_publisher", overrides=[("diagnostics.period", 0.1)])
    try:
        ParameterSpec(*threshold_parameters(())).declare(node, argv=[])
        diag = Diagnostics(node, "timer", lambda status: status.add("answer", 42))
        assert diag._pub.topic_name == TOPIC  # not /arm7/diagnostics
        got = []
        ros_node.node.create_subscription(DiagnosticArray, TOPIC, got.append, qos.DIAGNOSTICS)
        ros_node.executor.add_node(node)
        assert ros_node.spin_until(lambda: len(got) >= 3, 10.0), f"{len(got)} arrays in 10 s"
        status = got[-1].status[0]
        assert status.name == "/arm7/diag_publisher: timer" and status_values(status) == {"answer": "42"}
    finally:
        ros_node.executor.remove_node(node)
        node.destroy_node()
