"""The declarative parameter spec (cea_arm_ros.parameters): one validation path, one policy."""

from __future__ import annotations

import math

import pytest

from cea_arm_ros.parameters import (
    Param,
    ParameterError,
    ParameterSpec,
    command_line_parameters,
    non_negative,
    one_of,
    positive,
)

SPEC = ParameterSpec(
    Param("mode", str, "lockstep", "how to run", read_only=True, validator=one_of(["lockstep", "realtime"])),
    Param("rate", float, 1000.0, "publish rate [Hz]", range=(0.0, 1e9)),
    Param("step", float, 1e-4, "integration step [s]", range=(0.0, 1.0), open_low=True),
    Param("timeout", float, 0.1, "wall time [s]", validator=positive),
    Param("offset", list[float], [0.0, 0.0], "offsets [N m]"),
    Param("count", int, 0, "subscriptions", validator=non_negative),
    Param("topics", list[str], [""], "topic names"),
    Param("loop", bool, False, "start again at the end"),
)


def _node(ros_node, overrides=()):
    import rclpy
    from rclpy.parameter import Parameter

    return rclpy.create_node("spec_probe", context=ros_node.context, start_parameter_services=False,
                             parameter_overrides=[Parameter(name, value=value) for name, value in overrides])


@pytest.mark.parametrize("name, value, reason", [
    ("rate", "fast", "rate: expected a float, got 'fast'"),
    ("rate", -5.0, "rate: must be in [0, 1e+09], got -5.0"),
    ("timeout", 0.0, "timeout: must be > 0, got 0.0"),
    ("step", 0.0, "step: must be in (0, 1], got 0.0"),
    ("step", 1.5, "step: must be in (0, 1], got 1.5"),
    ("timeout", math.inf, "timeout: must be > 0, got inf"),
    ("mode", "fast", "mode: must be one of ['lockstep', 'realtime'], got 'fast'"),
    ("offset", [1.0, "a"], "offset: expected a list of floats, got [1.0, 'a']"),
    ("count", 1.5, "count: expected an integer, got 1.5"),
    ("count", True, "count: expected an integer, got True"),
    ("loop", 1, "loop: expected a bool, got 1"),
])
def test_check_names_the_parameter_the_value_and_the_rule(name, value, reason):
    with pytest.raises(ParameterError) as err:
        SPEC.check(name, value)
    assert str(err.value) == reason


def test_check_takes_integers_for_floats_and_returns_the_parameter_type():
    assert SPEC.check("rate", 500) == 500.0 and type(SPEC.check("rate", 500)) is float
    assert SPEC.check("offset", (1, 2.5)) == [1.0, 2.5]
    assert SPEC.check("topics", ["/a"]) == ["/a"]


def test_the_declared_constraint_is_the_rule_check_enforces():
    assert SPEC["rate"].constraint() == "in [0, 1e+09]" and SPEC.check("rate", 0.0) == 0.0
    assert SPEC["step"].constraint() == "in (0, 1]" and SPEC.check("step", 1.0) == 1.0
    assert SPEC["timeout"].constraint() == "> 0" and SPEC["count"].constraint() == ">= 0"
    assert SPEC["offset"].constraint() == ""


def test_a_spec_refuses_a_default_its_own_rules_refuse():
    with pytest.raises(ParameterError, match="timeout: must be > 0, got -1.0"):
        ParameterSpec(Param("timeout", float, -1.0, "wall time [s]", validator=positive))


def test_start_up_values_go_through_the_same_check(ros_node):
    node = _node(ros_node, [("rate", 250), ("count", 3)])
    try:
        values = SPEC.declare(node, argv=[])
        assert values["rate"] == 250.0 and type(values["rate"]) is float and values["count"] == 3
        assert node.get_parameter("rate").value == 250.0
        descriptor = node.describe_parameter("rate")
        assert descriptor.description == "publish rate [Hz]" and descriptor.additional_constraints == "in [0, 1e+09]"
        assert node.describe_parameter("mode").read_only
    finally:
        node.destroy_node()
    node = _node(ros_node, [("rate", -5.0)])
    try:
        with pytest.raises(ParameterError, match=r"^rate: must be in \[0, 1e\+09\], got -5.0$"):
            SPEC.declare(node, argv=[])
    finally:
        node.destroy_node()


def test_run_time_sets_are_checked_then_given_to_on_change(ros_node):
    from rclpy.parameter import Parameter

    changes = []

    def on_change(values):
        changes.append(values)
        return "count: the node refuses 7" if values.get("count") == 7 else ""

    node = _node(ros_node)
    try:
        SPEC.declare(node, on_change, argv=[])
        bad = node.set_parameters([Parameter("timeout", value=-1.0)])[0]
        assert not bad.successful and bad.reason == "timeout: must be > 0, got -1.0"
        wrong_type = node.set_parameters([Parameter("rate", value="fast")])[0]
        assert not wrong_type.successful and "rate" in wrong_type.reason
        read_only = node.set_parameters([Parameter("mode", value="realtime")])[0]
        assert not read_only.successful and "mode" in read_only.reason
        assert changes == []
        refused = node.set_parameters([Parameter("count", value=7)])[0]
        assert not refused.successful and refused.reason == "count: the node refuses 7"
        assert node.get_parameter("count").value == 0
        assert node.set_parameters([Parameter("rate", value=20)])[0].successful
        assert node.get_parameter("rate").value == 20.0 and type(node.get_parameter("rate").value) is float
        assert changes[-1] == {"rate": 20.0}
        assert node.set_parameters([Parameter("offset", value=[1, 2])])[0].successful
        assert node.get_parameter("offset").value == [1.0, 2.0] and changes[-1] == {"offset": [1.0, 2.0]}
        assert node.set_parameters([Parameter("use_sim_time", value=True)])[0].successful
        assert changes[-1] == {"use_sim_time": True}
    finally:
        node.destroy_node()


def test_command_line_parameters_reads_the_ros_args_of_this_node():
    argv = ["sim", "--ros-args", "-p", "rate:=2.0", "--param", "foo:=1", "-p", "other:bar:=1",
            "-p", "spec_probe:baz:=[1]", "-r", "__ns:=/a", "--", "-p", "not_ros:=1"]
    assert command_line_parameters(argv, "spec_probe") == ["rate", "foo", "baz"]
    assert command_line_parameters(["sim", "-p", "x:=1"], "spec_probe") == []


def test_an_unknown_command_line_parameter_is_warned_about(ros_node, capfd):
    node = _node(ros_node)
    try:
        SPEC.declare(node, argv=["sim", "--ros-args", "-p", "rat:=2.0", "-p", "use_sim_time:=true",
                                 "-p", "qos_overrides./clock.publisher.depth:=1", "-p", "rate:=2.0"])
    finally:
        node.destroy_node()
    err = capfd.readouterr().err
    assert "unknown parameter 'rat' given with -p: spec_probe has no such parameter" in err
    assert "'use_sim_time'" not in err and "qos_overrides" not in err and "'rate'" not in err
