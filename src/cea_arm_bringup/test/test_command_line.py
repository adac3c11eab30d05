"""Every node executable of the stack on its command line: ``--help`` prints the usage and the
parameters and exits 0 without starting anything; an invalid parameter at start-up is one
log line naming it and exit status 1 (``cea_arm_ros.node_main``); an argument the node does
not take is one line and exit status 2."""

from __future__ import annotations

import subprocess

import pytest

from cea_arm_ros.processes import resolve_executable, ros_environment

#: (package, executable, a bad start-up parameter, the words of its refusal, positional arguments)
NODES = [
    ("cea_arm_sim", "sim", "publish_rate:=-5.0", "invalid parameter publish_rate: must be in", ()),
    ("cea_arm_control", "controller", "state_timeout:=-1.0", "invalid parameter state_timeout: must be in", ()),
    ("cea_arm_planner", "planner", "cartesian_speed:=-1.0", "invalid parameter cartesian_speed: must be > 0", ()),
    ("cea_arm_bag", "recorder", "drain_period:=5.0", "invalid parameter drain_period: must be in", ()),
    ("cea_arm_bag", "replay", "rate:=-1.0", "invalid parameter rate: must be > 0", ("BAG",)),
    ("cea_arm_bringup", "arm_markers", "rate:=-1.0", "invalid parameter rate:", ()),
]
IDS = [exe for _pkg, exe, *_ in NODES]


def _bag(path) -> str:
    """A one-message bag for replay."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from cea_arm_bag import BagWriter, offered_qos_yaml
    from cea_arm_ros import qos

    writer = BagWriter(path)
    channel = writer.add_topic("/joint_states", "sensor_msgs/msg/JointState",
                               offered_qos_yaml=offered_qos_yaml([qos.JOINT_STATES]))
    writer.write(channel, serialize_message(JointState(name=["joint1"], position=[0.0])), 1, 1, 1)
    writer.close()
    return str(path)


def _run(package, executable, args, cwd, ros_domain_id, timeout=90.0):
    command = [str(resolve_executable(package, executable)), *map(str, args)]
    return subprocess.run(command, cwd=cwd, env=ros_environment(ros_domain_id), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def _positional(positional, tmp_path):
    return [_bag(tmp_path / "in.mcap") if p == "BAG" else p for p in positional]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("package, executable, bad, refusal, positional", NODES, ids=IDS)
def test_help_prints_the_parameters_and_exits_0(package, executable, bad, refusal, positional, tmp_path,
                                               ros_domain_id):
    for flag in ("--help", "-h"):
        res = _run(package, executable, [flag], tmp_path, ros_domain_id)
        assert res.returncode == 0, (flag, res.stdout, res.stderr)
        assert res.stdout.startswith(f"usage: {executable}"), res.stdout[:200]
        name = bad.partition(":=")[0]
        assert f"  {name} (" in res.stdout, f"parameter {name} not in the help:\n{res.stdout}"
        assert "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == [], "--help created files (started the node?)"


@pytest.mark.timeout(120)
@pytest.mark.parametrize("package, executable, bad, refusal, positional", NODES, ids=IDS)
def test_an_invalid_parameter_is_one_line_and_exit_1(package, executable, bad, refusal, positional, tmp_path,
                                                    ros_domain_id):
    args = [*_positional(positional, tmp_path), "--ros-args", "-p", bad]
    if executable == "recorder":
        args += ["-p", f"output:={tmp_path / 'out.mcap'}"]
    res = _run(package, executable, args, tmp_path, ros_domain_id)
    output = (res.stdout + res.stderr).strip().splitlines()
    assert res.returncode == 1, (res.returncode, output)
    assert len(output) == 1 and refusal in output[0], output


@pytest.mark.timeout(120)
@pytest.mark.parametrize("package, executable, bad, refusal, positional", NODES, ids=IDS)
def test_an_unexpected_argument_is_one_line_and_exit_2(package, executable, bad, refusal, positional, tmp_path,
                                                      ros_domain_id):
    res = _run(package, executable, [*_positional(positional, tmp_path), "extra.mcap"], tmp_path, ros_domain_id)
    output = (res.stdout + res.stderr).strip().splitlines()
    assert res.returncode == 2 and len(output) == 1 and output[0].startswith(f"usage: {executable}"), output
    res = _run(package, executable, ["--verbose"], tmp_path, ros_domain_id)
    assert res.returncode == 2 and "unknown option --verbose" in res.stderr, res.stderr
