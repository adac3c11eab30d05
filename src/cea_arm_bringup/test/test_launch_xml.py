"""The launch XML subset reader (cea_arm_bringup.launch_xml) on the shipped stack.launch.xml and on
small files: exact command lines, arguments, scoping, skipped packages, and every error it must raise.

The expected command lines are written out by hand from launch_ros's rules (name, namespace,
parameter files, name/value parameters, remappings); the share path comes from the ament index.
"""

import re
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from ament_index_python.packages import get_package_share_directory

from cea_arm_bringup.launch_xml import (
    LaunchFileError, declared_arguments, load_launch, package_installed, stack_launch_file,
)

STACK = Path(__file__).resolve().parents[1] / "launch" / "stack.launch.xml"
DOC = Path(__file__).resolve().parents[1] / "doc" / "launch.md"
PARAMS = str(Path(get_package_share_directory("cea_arm_bringup")) / "config" / "stack.yaml")


def _commands(nodes):
    return {n.name: [n.package, n.executable, *n.ros_arguments()] for n in nodes}


def _write(tmp_path, body: str) -> Path:
    path = tmp_path / "t.launch.xml"
    path.write_text(f'<?xml version="1.0"?>\n<launch>\n{body}\n</launch>\n')
    return path


def test_installed_file_is_the_source_file():
    assert stack_launch_file().read_text() == STACK.read_text()


#: The packages of this repository: the stack's defaults need no other (they run on every install).
OURS = (lambda pkg: pkg.startswith("cea_arm_"))


def test_stack_defaults_exact_command_lines():
    nodes = load_launch(STACK, is_installed=OURS)
    assert [n.name for n in nodes] == ["cea_arm_recorder", "cea_arm_controller", "cea_arm_planner", "cea_arm_markers",
                                       "cea_arm_sim"]
    assert _commands(nodes) == {
        "cea_arm_recorder": ["cea_arm_bag", "recorder", "--ros-args", "-r", "__node:=cea_arm_recorder",
                             "--params-file", PARAMS, "-p", "use_sim_time:=true", "-p", "output:=''"],
        "cea_arm_controller": ["cea_arm_control", "controller", "--ros-args", "-r", "__node:=cea_arm_controller",
                               "--params-file", PARAMS, "-p", "mode:=lockstep"],
        "cea_arm_planner": ["cea_arm_planner", "planner", "--ros-args", "-r", "__node:=cea_arm_planner",
                            "--params-file", PARAMS, "-p", "wait_for_subscribers:=1"],
        # No robot_state_publisher by default: arm_markers publishes robot_description.
        "cea_arm_markers": ["cea_arm_bringup", "arm_markers", "--ros-args", "-r", "__node:=cea_arm_markers",
                            "--params-file", PARAMS, "-p", "publish_robot_description:=true",
                            "-p", "publish_tf:=true"],
        "cea_arm_sim": ["cea_arm_sim", "sim", "--ros-args", "-r", "__node:=cea_arm_sim",
                        "--params-file", PARAMS, "-p", "mode:=lockstep", "-p", "start_subscribers:=0"],
    }


def test_stack_with_the_demos_arguments(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters: {}\n")
    nodes = load_launch(STACK, {"namespace": "/arm1", "mode": "realtime", "use_sim_time": "false",
                                "params_file": str(params), "bag": "runs/b.mcap", "start_subscribers": "4",
                                "wait_for_subscribers": "4", "robot_state_publisher": "false"})
    ns = ["-r", "__ns:=/arm1", "--params-file", str(params)]
    assert _commands(nodes) == {
        "cea_arm_recorder": ["cea_arm_bag", "recorder", "--ros-args", "-r", "__node:=cea_arm_recorder", *ns,
                             "-p", "use_sim_time:=false", "-p", "output:=runs/b.mcap"],
        "cea_arm_controller": ["cea_arm_control", "controller", "--ros-args", "-r", "__node:=cea_arm_controller",
                               *ns, "-p", "mode:=realtime"],
        "cea_arm_planner": ["cea_arm_planner", "planner", "--ros-args", "-r", "__node:=cea_arm_planner", *ns,
                            "-p", "wait_for_subscribers:=4"],
        "cea_arm_markers": ["cea_arm_bringup", "arm_markers", "--ros-args", "-r", "__node:=cea_arm_markers", *ns,
                            "-p", "publish_robot_description:=true", "-p", "publish_tf:=true"],
        "cea_arm_sim": ["cea_arm_sim", "sim", "--ros-args", "-r", "__node:=cea_arm_sim", *ns,
                        "-p", "mode:=realtime", "-p", "start_subscribers:=4"],
    }


@pytest.mark.parametrize("given, namespace", [("arm1", "/arm1"), ("/arm1/", "/arm1"), ("/", ""), ("/a/b", "/a/b")])
def test_stack_namespace_forms(given, namespace):
    assert {n.namespace for n in load_launch(STACK, {"namespace": given})} == {namespace}


@pytest.mark.parametrize("part, names", [
    ("all", ["cea_arm_recorder", "cea_arm_controller", "cea_arm_planner", "cea_arm_markers", "cea_arm_sim"]),
    ("robot", ["cea_arm_controller", "cea_arm_sim"]),
    ("workstation", ["cea_arm_recorder", "cea_arm_planner", "cea_arm_markers"]),
])
def test_part_splits_the_stack_over_two_hosts(part, names):
    nodes = load_launch(STACK, {"part": part, "mode": "realtime"})
    assert [n.name for n in nodes] == names
    # Each node's command line is the one it has in the whole stack.
    whole = _commands(load_launch(STACK, {"mode": "realtime"}))
    assert _commands(nodes) == {name: whole[name] for name in names}


def test_part_workstation_without_recording_starts_the_planner_only():
    nodes = load_launch(STACK, {"part": "workstation", "record": "false", "markers": "false"})
    assert [n.name for n in nodes] == ["cea_arm_planner"]
    with pytest.raises(LaunchFileError, match=r"launch argument 'part' is 'sim', not one of all, robot, workstation"):
        load_launch(STACK, {"part": "sim"})


def test_record_false_skips_the_recorder():
    nodes = load_launch(STACK, {"record": "false"})
    assert [n.name for n in nodes] == ["cea_arm_controller", "cea_arm_planner", "cea_arm_markers", "cea_arm_sim"]


URDF = Path(get_package_share_directory("cea_arm_bringup")) / "urdf" / "cea_arm.urdf"


def _markers_publish(nodes) -> str:
    """arm_markers' publish_robot_description, which its publish_tf always equals (one publisher
    of the description and TF: arm_markers or robot_state_publisher)."""
    (markers,) = [n for n in nodes if n.name == "cea_arm_markers"]
    values = dict(markers.params)
    assert values["publish_tf"] == values["publish_robot_description"], values
    return values["publish_robot_description"]


def test_one_publisher_of_robot_description():
    """By default arm_markers publishes robot_description; with robot_state_publisher:=true
    (where installed) robot_state_publisher does and arm_markers does not; markers:=false
    starts neither, whatever robot_state_publisher says."""
    installed = (lambda pkg: True)
    nodes = load_launch(STACK, is_installed=installed)
    assert "robot_state_publisher" not in [n.name for n in nodes] and _markers_publish(nodes) == "true"
    nodes = load_launch(STACK, {"robot_state_publisher": "true"}, is_installed=installed)
    assert [n.name for n in nodes] == ["robot_state_publisher", "cea_arm_recorder", "cea_arm_controller",
                                       "cea_arm_planner", "cea_arm_markers", "cea_arm_sim"]
    assert _markers_publish(nodes) == "false"
    (rsp,) = [n for n in nodes if n.name == "robot_state_publisher"]
    assert (rsp.package, rsp.executable, rsp.param_files) == ("robot_state_publisher", "robot_state_publisher", ())
    assert rsp.params == (("robot_description", URDF.read_text()),)
    for rsp_value in ("true", "false"):
        names = [n.name for n in load_launch(STACK, {"markers": "false", "robot_state_publisher": rsp_value},
                                             is_installed=installed)]
        assert names == ["cea_arm_recorder", "cea_arm_controller", "cea_arm_planner", "cea_arm_sim"]


@pytest.mark.parametrize("part", ["all", "workstation"])
def test_robot_state_publisher_comes_first(part):
    """ros2 launch fails on a node whose package is missing when it reaches it; the processes
    it has started before are left running: the one node from outside this repository goes first."""
    nodes = load_launch(STACK, {"robot_state_publisher": "true", "part": part}, is_installed=lambda pkg: True)
    assert nodes[0].name == "robot_state_publisher"
    assert all(n.package.startswith("cea_arm_") for n in nodes[1:])


def test_robot_description_reads_as_launch_ros_reads_a_parameter():
    """launch_ros reads a substituted ``<param value=>`` as YAML: the URDF must come out of it as
    one string, the same XML (whitespace apart: YAML folds the lines)."""
    import yaml

    (rsp,) = [n for n in load_launch(STACK, {"robot_state_publisher": "true"}, is_installed=lambda pkg: True)
              if n.name == "robot_state_publisher"]
    text = dict(rsp.params)["robot_description"]
    value = yaml.safe_load(text)
    assert isinstance(value, str)
    assert ET.canonicalize(value, strip_text=True) == ET.canonicalize(URDF.read_text(), strip_text=True)


def test_robot_state_publisher_where_not_installed_is_an_error_as_in_ros2_launch():
    arguments = {"robot_state_publisher": "true"}
    if package_installed("robot_state_publisher"):       # a Jazzy install: it starts
        assert load_launch(STACK, arguments)[0].name == "robot_state_publisher"
        return
    with pytest.raises(LaunchFileError, match=r"stack.launch.xml:\d+: <node>: node robot_state_publisher "
                                              r"\(robot_state_publisher robot_state_publisher\): package "
                                              r"'robot_state_publisher' not found \(not in the ament index; "
                                              r"ros2 launch fails here too\)"):
        load_launch(STACK, arguments)


def test_stack_argument_errors():
    with pytest.raises(LaunchFileError, match=r"launch argument 'mode' is 'fast', not one of lockstep, realtime"):
        load_launch(STACK, {"mode": "fast"})
    # The record argument's choices are exactly true and false (a condition alone would take 1 or False).
    with pytest.raises(LaunchFileError, match=r"launch argument 'record' is '1', not one of true, false"):
        load_launch(STACK, {"record": "1"})
    with pytest.raises(LaunchFileError, match=r"unknown launch argument\(s\) moed, recrod; the file declares: bag, "):
        load_launch(STACK, {"moed": "realtime", "recrod": "true"})
    with pytest.raises(LaunchFileError, match=r"stack.launch.xml:\d+: <push-ros-namespace>: "
                                              r"namespace='\$\(var namespace\)' gives '/1arm' \(in /\), not a valid"):
        load_launch(STACK, {"namespace": "/1arm"})


def test_declared_arguments_and_their_documentation():
    args = declared_arguments(STACK)
    assert list(args) == ["namespace", "part", "mode", "use_sim_time", "params_file", "record", "bag",
                          "start_subscribers", "wait_for_subscribers", "markers", "robot_state_publisher"]
    assert all(args.values()), "every argument has a description"
    doc = DOC.read_text()
    for name in args:
        assert f"`{name}`" in doc, f"doc/launch.md does not describe the argument {name}"


def _as_rclpy_reads_it(node_launch, domain_id):
    """(node name, namespace, {parameter: value}) a node started with ``node_launch``'s
    --ros-args gets from rcl (which reads each -p value as YAML, as launch_ros reads a param's)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    ctx = Context()
    rclpy.init(args=["t", *node_launch.ros_arguments()], context=ctx, domain_id=domain_id)
    try:
        node = Node("t", context=ctx, automatically_declare_parameters_from_overrides=True,
                    start_parameter_services=False)
        try:
            values = {name: p.value for name, p in node.get_parameters_by_prefix("").items()}
            return node.get_name(), node.get_namespace(), values
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_the_command_lines_parse_as_launch_would_type_them(ros_domain_id):
    by_name = {n.name: n for n in load_launch(STACK)}
    name, ns, values = _as_rclpy_reads_it(by_name["cea_arm_recorder"], ros_domain_id)
    # The bag default '' is the empty string: the recorder then names the bag itself.
    assert (name, ns, values["use_sim_time"], values["output"]) == ("cea_arm_recorder", "/", True, "")
    _, _, values = _as_rclpy_reads_it(by_name["cea_arm_sim"], ros_domain_id)
    assert (values["mode"], values["start_subscribers"]) == ("lockstep", 0)
    _, _, values = _as_rclpy_reads_it(by_name["cea_arm_planner"], ros_domain_id)
    assert values["wait_for_subscribers"] == 1
    _, _, values = _as_rclpy_reads_it(by_name["cea_arm_markers"], ros_domain_id)
    assert values["publish_robot_description"] is True
    recorder = next(n for n in load_launch(STACK, {"bag": "runs/x.mcap", "namespace": "/arm1"})
                    if n.name == "cea_arm_recorder")
    _, ns, values = _as_rclpy_reads_it(recorder, ros_domain_id)
    assert (ns, values["output"]) == ("/arm1", "runs/x.mcap")


def test_let_group_scope_namespaces_remaps_and_parameter_order(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters: {}\n")
    path = _write(tmp_path, f"""
  <arg name="ns" default="robot"/>
  <let name="rate" value="500.0"/>
  <group>
    <push-ros-namespace namespace="$(var ns)"/>
    <let name="rate" value="250.0"/>
    <group>
      <push_ros_namespace namespace="inner"/>
      <node pkg="cea_arm_sim" exec="sim" name="a">
        <param name="publish_rate" value="$(var rate)"/>
        <param from="{params}"/>
        <remap from="/clock" to="/$(var ns)/clock"/>
      </node>
    </group>
    <node pkg="cea_arm_sim" exec="sim" namespace="/abs"/>
    <node pkg="cea_arm_sim" exec="sim" namespace="rel" name="c"/>
  </group>
  <node pkg="cea_arm_control" exec="controller" name="d">
    <param name="rate" value="$(var rate)"/>
  </node>""")
    a, b, c, d = load_launch(path)
    # Parameter files first, then the name/value parameters (launch_ros's order, whatever the file's).
    assert a.ros_arguments() == ["--ros-args", "-r", "__node:=a", "-r", "__ns:=/robot/inner", "--params-file",
                                 str(params), "-p", "publish_rate:=250.0", "-r", "/clock:=/robot/clock"]
    assert b.ros_arguments() == ["--ros-args", "-r", "__ns:=/abs"] and b.name is None
    assert c.namespace == "/robot/rel"
    # Out of the group: its let and its namespace are gone.
    assert d.ros_arguments() == ["--ros-args", "-r", "__node:=d", "-p", "rate:=500.0"]
    assert a.line == 11 and d.line == 20


@pytest.mark.parametrize("condition, started", [
    ('if="true"', True), ('if="True"', True), ('if="1"', True), ('if="false"', False), ('if="0"', False),
    ('unless="true"', False), ('unless="FALSE"', True),
])
def test_conditions(tmp_path, condition, started):
    path = _write(tmp_path, f'<node pkg="cea_arm_sim" exec="sim" {condition}/>')
    assert len(load_launch(path)) == int(started)


def test_nested_substitutions_and_file_content(tmp_path):
    text = tmp_path / "desc.txt"
    text.write_text("<robot name='a'/>\n")
    path = _write(tmp_path, f"""
  <arg name="dir" default="{tmp_path}"/>
  <let name="pkg" value="cea_arm_sim"/>
  <let name="file" value="$(var dir)/desc.txt"/>
  <node pkg="cea_arm_sim" exec="sim" name="a">
    <param name="d" value="$(file-content $(var file))"/>
    <param name="p" value="$(find-pkg-share $(var pkg))/x"/>
  </node>""")
    (node,) = load_launch(path)
    assert node.params == (("d", "<robot name='a'/>\n"),
                           ("p", get_package_share_directory("cea_arm_sim") + "/x"))


def test_conditions_on_groups_and_lets(tmp_path):
    path = _write(tmp_path, """
  <arg name="two" default="false"/>
  <let name="n" value="one"/>
  <let name="n" value="two" if="$(var two)"/>
  <group unless="$(var two)"><node pkg="cea_arm_sim" exec="sim" name="$(var n)"/></group>
  <group if="$(var two)"><node pkg="cea_arm_control" exec="controller" name="$(var n)"/></group>""")
    assert [(n.package, n.name) for n in load_launch(path)] == [("cea_arm_sim", "one")]
    assert [(n.package, n.name) for n in load_launch(path, {"two": "true"})] == [("cea_arm_control", "two")]


@pytest.mark.parametrize("left, right, equal", [
    ("robot", "robot", True), ("robot", "workstation", False), ("True", "1", True), ("false", "0", True),
    ("true", "0", False), ("1.0", "1", True), ("2", "2.5", False), ("1", "one", False),
])
def test_equals_and_not_equals_compare_as_launch_does(tmp_path, left, right, equal):
    # launch's EqualsSubstitution: booleans as booleans, numbers as numbers, else text.
    path = _write(tmp_path, f"""
  <arg name="left" default="{left}"/>
  <node pkg="cea_arm_sim" exec="sim" name="eq" if="$(equals $(var left) {right})"/>
  <node pkg="cea_arm_sim" exec="sim" name="ne" if="$(not-equals $(var left) {right})"/>
  <let name="text" value="[$(equals $(var left) {right})]"/>
  <node pkg="cea_arm_sim" exec="sim" name="t"><param name="v" value="$(var text)"/></node>""")
    nodes = load_launch(path)
    assert [n.name for n in nodes] == ["eq" if equal else "ne", "t"]
    assert nodes[-1].params == (("v", f"[{'true' if equal else 'false'}]"),)


def test_uninstalled_package_is_an_error(tmp_path):
    path = _write(tmp_path, """
  <node pkg="cea_arm_sim" exec="sim" name="cea_arm_sim"/>
  <node pkg="robot_state_publisher" exec="robot_state_publisher" name="robot_state_publisher"/>""")
    with pytest.raises(LaunchFileError) as err:
        load_launch(path, is_installed=lambda pkg: pkg != "robot_state_publisher")
    assert str(err.value) == (f"{path}:5: <node>: node robot_state_publisher (robot_state_publisher "
                              "robot_state_publisher): package 'robot_state_publisher' not found (not in the "
                              "ament index; ros2 launch fails here too)")
    # Not started, not checked: a condition that is false never asks.
    path = _write(tmp_path, '<node pkg="robot_state_publisher" exec="robot_state_publisher" if="false"/>')
    assert load_launch(path, is_installed=lambda pkg: False) == []


def test_package_installed_reads_the_ament_index(tmp_path):
    assert package_installed("cea_arm_sim") and not package_installed("cea_arm_no_such_package")
    path = _write(tmp_path, '<node pkg="cea_arm_no_such_package" exec="x"/>')
    with pytest.raises(LaunchFileError, match=r":3: <node>: node x \(cea_arm_no_such_package x\): package "
                                              r"'cea_arm_no_such_package' not found"):
        load_launch(path)


@pytest.mark.parametrize("body, message", [
    ('<include file="x.launch.xml"/>', r":3: <include>: unsupported tag in <launch> \(this subset reads: arg, "),
    ('<group if="false"><executable cmd="ls"/></group>', r":3: <executable>: unsupported tag in <group>"),
    ('<node pkg="cea_arm_sim" exec="sim" respawn="true"/>', r":3: <node>: unsupported attribute\(s\) respawn"),
    ('<group scoped="false"/>', r":3: <group>: unsupported attribute\(s\) scoped \(this subset reads: if, unless\)"),
    ('<node pkg="cea_arm_sim" exec="sim">\n<env name="A" value="1"/></node>', r":4: <env>: unsupported tag in <node>"),
    ('<node pkg="cea_arm_sim" exec="sim">\n<param name="a">\n<param name="b" value="1"/></param></node>',
     r":5: <param>: unsupported tag in <param> \(it takes none\)"),
    ('<node pkg="cea_arm_sim" exec="sim" name="$(eval 1+1)"/>',
     r":3: <node>: name: substitution \$\(eval 1\+1\) is outside this subset \(supported: \$\(var NAME\), "),
    ('<let name="a" value="x"/><let name="b" value="$(find-pkg-share $(var a)"/>',
     r":3: <let>: value=.*unterminated substitution"),
    ('<let name="a" value="$(file-content /nonexistent/a.urdf)"/>',
     r":3: <let>: value: \$\(file-content /nonexistent/a.urdf\): cannot read the file"),
    ("<let name=\"a\" value=\"$(file-content 'a b.urdf')\"/>", r"in a substitution's argument is outside this subset"),
    ('<let name="a" value="$(var)"/>', r"substitution \$\(var\) is outside this subset"),
    ('<let name="a" value="$(var b"/>', r":3: <let>: value=.*unterminated substitution"),
    ('<let name="b" value="x"/><let name="a" value="$(equals $(var b) x"/>',
     r":3: <let>: value=.*unterminated substitution '\$\(equals \$\(var b\) x'"),
    ('<let name="a" value="cea_arm_no_such_package"/><let name="b" value="$(find-pkg-share $(var a))/x"/>',
     r":3: <let>: value: \$\(find-pkg-share cea_arm_no_such_package\): package not in the ament index"),
    ('<let name="b" value="$(find-pkg-share a.b)"/>', r":3: <let>: value: \$\(find-pkg-share a.b\): 'a.b' is not a valid"),
    ('<let name="a" value="$(equals x)"/>', r"value: substitution \$\(equals x\) is outside this subset"),
    ("<let name=\"a\" value=\"$(equals 'a b' c)\"/>", r"in a substitution's argument is outside this subset"),
    ('<let name="a" value="\\$(var b)"/>', r"<let>: value=.*escapes \(backslashes\) are outside this subset"),
    ('<node pkg="cea_arm_sim" exec="sim" name="$(var nothing)"/>',
     r"name: \$\(var nothing\): no launch argument or let named 'nothing' is set here"),
    ('<node pkg="cea_arm_sim" exec="sim"><param from="$(find-pkg-share cea_arm_no_such_package)/a.yaml"/></node>',
     r"\$\(find-pkg-share cea_arm_no_such_package\): package not in the ament index"),
    ('<node pkg="cea_arm_sim" exec="sim"><param from="/nonexistent/p.yaml"/></node>',
     r"<param>: parameter file /nonexistent/p.yaml does not exist"),
    ('<node pkg="cea_arm_sim" exec="sim"><param name="a" value=""/></node>', r"<param>: value='' is empty"),
    ('<node pkg="cea_arm_sim" exec="sim"><param name="a" from="x"/></node>', r"'from' excludes 'name' and 'value'"),
    ('<node pkg="cea_arm_sim" exec="sim"><param name="a"/></node>', r"needs either 'from', or 'name' and 'value'"),
    ('<node exec="sim"/>', r"<node>: attribute 'pkg' is required"),
    ('<node pkg="cea_arm_sim" exec="sim" name="a/b"/>', r"node name 'a/b' is not a valid ROS node name"),
    ('<node pkg="cea_arm_sim" exec="sim" output="file"/>', r"output='file': not one of both, log, screen"),
    ('<node pkg="cea_arm_sim" exec="sim" if="yes"/>', r"if='yes' gives 'yes', not true/false/1/0"),
    ('<node pkg="cea_arm_sim" exec="sim" if="1" unless="0"/>', r"'if' and 'unless' exclude each other"),
    ('<arg name="robot" description="which arm"/>', r":3: <arg>: required launch argument 'robot' was not given "
                                                     r"\(which arm\)"),
    ('<node pkg="cea_arm_sim" exec="sim">remap me</node>', r":3: text 'remap me' outside the launch XML subset"),
    ('<node pkg="cea_arm_sim" exec="sim">', r"not well-formed XML"),
])
def test_errors_name_what_and_where(tmp_path, body, message):
    path = _write(tmp_path, body)
    with pytest.raises(LaunchFileError, match=message) as err:
        load_launch(path)
    assert str(err.value).startswith(f"{path}:")


def test_root_must_be_launch(tmp_path):
    path = tmp_path / "t.xml"
    path.write_text('<launch_file><node pkg="a" exec="b"/></launch_file>')
    with pytest.raises(LaunchFileError, match=r"t.xml:1: the root tag is <launch_file>, not <launch>"):
        load_launch(path)


# What ROS 2 Jazzy's launch/launch_ros XML front end reads, per tag (their parse methods:
# Action.parse adds if/unless to every action; ExecuteProcess.parse and Node.parse the node's;
# DeclareLaunchArgument, SetLaunchConfiguration, GroupAction, PushRosNamespace), independently
# of the subset the reader above implements.
JAZZY_ACTION_ATTRIBUTES = {
    "arg": {"name", "default", "description"},
    "let": {"name", "value"},
    "group": {"scoped", "forwarding"},
    "push-ros-namespace": {"namespace"},
    "node": {"pkg", "exec", "name", "namespace", "args", "ros_args", "exec_name", "output", "respawn",
             "respawn_delay", "launch-prefix", "cwd", "emulate_tty", "shell", "sigterm_timeout",
             "sigkill_timeout"},
}
JAZZY_CHILD_ATTRIBUTES = {"arg": {"choice": {"value"}}, "group": {"keep": {"name", "value"}},
                          "node": {"param": {"name", "value", "from", "sep"}, "remap": {"from", "to"},
                                   "env": {"name", "value"}}}
# file-content: launch's FileContent, in Jazzy (its release's launch changelog: "Add file-content
# launch substitution (#708)").
JAZZY_SUBSTITUTIONS = {"var", "find-pkg-share", "find-pkg-prefix", "find-exec", "env", "optenv", "eval",
                       "command", "dirname", "filename", "anon", "not", "and", "or", "equals", "not-equals",
                       "file-content"}


def test_stack_file_is_jazzy_launch_xml():
    root = ET.parse(STACK).getroot()
    assert root.tag == "launch" and not root.attrib

    def walk(parent):
        for el in parent:
            assert el.tag in JAZZY_ACTION_ATTRIBUTES, f"<{el.tag}> is not a Jazzy launch XML action"
            assert set(el.attrib) <= JAZZY_ACTION_ATTRIBUTES[el.tag] | {"if", "unless"}, (el.tag, el.attrib)
            children = JAZZY_CHILD_ATTRIBUTES.get(el.tag, {})
            for child in el:
                if el.tag == "group" and child.tag in JAZZY_ACTION_ATTRIBUTES:
                    continue
                assert child.tag in children, f"<{child.tag}> is not read inside <{el.tag}>"
                assert set(child.attrib) <= children[child.tag], (child.tag, child.attrib)
            if el.tag == "group":
                walk(el)

    walk(root)
    # Every substitution is one launch knows, every $(var) names an argument declared before
    # it, and every default is among its argument's choices.
    declared, lets = [], []
    for el in root.iter():
        for value in el.attrib.values():
            for kind in re.findall(r"\$\(([^\s()]*)", value):
                assert kind in JAZZY_SUBSTITUTIONS, value
            for name in re.findall(r"\$\(var ([^\s()]*)\)", value):
                assert name in declared or name in lets, f"$(var {name}) before its <arg> or <let>"
        if el.tag == "let":
            lets.append(el.get("name"))
        if el.tag == "arg":
            declared.append(el.get("name"))
            choices = [c.get("value") for c in el.iter("choice")]
            assert not choices or el.get("default") in choices, el.attrib
    # Each node of this repository: the same params_file argument (robot_state_publisher none).
    for node in root.iter("node"):
        files = [p.get("from") for p in node.iter("param") if "from" in p.attrib]
        assert files == (["$(var params_file)"] if node.get("pkg").startswith("cea_arm_") else []), node.attrib


def test_required_attributes_are_checked_before_anything_runs(tmp_path):
    path = _write(tmp_path, '<group if="false"><arg default="x"/></group>')
    with pytest.raises(LaunchFileError, match=r":3: <arg>: attribute 'name' is required"):
        load_launch(path)
    with pytest.raises(LaunchFileError, match=r":3: <arg>: attribute 'name' is required"):
        declared_arguments(path)


def test_the_demo_starts_the_file_with_the_simulator_last():
    from cea_arm_bringup.demo_stack import RunFailed, stack_nodes

    nodes = stack_nodes({"mode": "realtime", "start_subscribers": "4"}, True)
    assert [n.name for n in nodes] == ["cea_arm_recorder", "cea_arm_controller", "cea_arm_planner", "cea_arm_markers",
                                       "cea_arm_sim"]
    assert nodes[-1].params == (("mode", "realtime"), ("start_subscribers", "4"))
    with pytest.raises(RunFailed, match=r"starts no node named cea_arm_recorder; the demo needs cea_arm_recorder, "):
        stack_nodes({"record": "false"})
    with pytest.raises(RunFailed, match=r"starts no node named cea_arm_markers; the demo needs .*cea_arm_markers"):
        stack_nodes({"markers": "false"}, True)
    assert [n.name for n in stack_nodes({"markers": "false"})] == [
        "cea_arm_recorder", "cea_arm_controller", "cea_arm_planner", "cea_arm_sim"]
