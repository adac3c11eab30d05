"""Every node executable of the stack on its command line: ``--help`` prints the usage and the
parameters and exits 0 without starting anything; an invalid parameter at start-up is one
log line naming it and exit status 1 (``cea_arm_ros.node_main``); an argument the node does
not take is one line and exit status 2."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from cea_arm_ros.processes import resolve_executable, ros_environment

#: The recorded sample run (a bag rerun can take).
SAMPLE = Path(__file__).resolve().parents[3] / "bags" / "sample_demo.mcap"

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


# ----- every executable, the kinds of bad command line -----------------------------------------------
#: (package, executable, positional arguments, the ROS-argument mistake it is given): every executable
#: that takes --ros-args, each with one of the three kinds rcl refuses (each kind on two or three
#: executables; every kind takes one path, node_main.without_ros_args, whose every case
#: cea_arm_ros/test/test_command_line.py checks in-process). Unknown options of the nodes:
#: test_an_unexpected_argument_is_one_line_and_exit_2.
ROS_ARGS_MISTAKES = [
    ("cea_arm_sim", "sim", (), "missing"),
    ("cea_arm_control", "controller", (), "malformed"),
    ("cea_arm_planner", "planner", (), "trailing -p"),
    ("cea_arm_bag", "recorder", (), "missing"),
    ("cea_arm_bag", "replay", ("BAG",), "malformed"),
    ("cea_arm_bringup", "arm_markers", (), "trailing -p"),
    ("cea_arm_bringup", "demo", (), "missing"),
    ("cea_arm_bringup", "container", ("sim",), "malformed"),
]
#: Concurrent processes of the bad-command-line test (each is an interpreter importing its node).
WORKERS = 4


def _bad_command_lines(tmp_path):
    """(name, package, executable, argv, exit status, lines of output, words of the last line): every
    executable of the packages' console_scripts given something a user can get wrong."""
    missing = tmp_path / "missing.yaml"
    malformed = tmp_path / "malformed.yaml"
    malformed.write_text("a: [b\n")
    existing = tmp_path / "existing.txt"
    existing.write_text("not a folder\n")
    bag = _bag(tmp_path / "in.mcap")
    mistakes = {
        "missing": (["--params-file", missing], f"invalid ROS arguments: --params-file {missing}: no such file"),
        "malformed": (["--params-file", malformed],
                      f"invalid ROS arguments: Couldn't parse params file: '--params-file {malformed}'"),
        "trailing -p": (["-p"], "invalid ROS arguments: Couldn't parse trailing -p flag"),
    }
    cases = []
    for package, exe, positional, kind in ROS_ARGS_MISTAKES:
        args, words = mistakes[kind]
        cases.append((f"{exe} {kind} params", package, exe,
                      [*(bag if p == "BAG" else p for p in positional), "--ros-args", *args], 1, 1, f"{exe}: {words}"))
    for package, exe, bad, refusal, _positional in NODES:  # a well-formed params file holding a bad value
        if exe in ("sim", "arm_markers"):
            name, _, value = bad.partition(":=")
            params = tmp_path / f"{exe}_params.yaml"
            params.write_text(f"/**:\n  ros__parameters:\n    {name}: {value}\n")
            cases.append((f"{exe} bad value in a params file", package, exe, ["--ros-args", "--params-file", params],
                          1, 1, refusal))
    cases += [
        ("demo unknown option", "cea_arm_bringup", "demo", ["--bogus"], 2, 2, "error: unrecognized arguments: --bogus"),
        ("recorder output in a missing folder", "cea_arm_bag", "recorder",
         ["--ros-args", "-p", f"output:={tmp_path / 'typo' / 'run.mcap'}"], 1, 1,
         f"no folder {tmp_path / 'typo'} (create it first"),
        ("urdf -o into a missing folder", "cea_arm_model", "urdf", ["-o", tmp_path / "typo" / "arm.urdf"], 1, 1,
         f"urdf: cannot write -o {tmp_path / 'typo' / 'arm.urdf'}: {tmp_path / 'typo'}: no such folder"),
        ("urdf -o onto a folder", "cea_arm_model", "urdf", ["-o", tmp_path], 1, 1,
         f"urdf: cannot write -o {tmp_path}: {tmp_path}: Is a directory"),
        ("urdf --params missing", "cea_arm_model", "urdf", ["--params", tmp_path / "missing.toml"], 1, 1,
         f"urdf: parameter file not found: {tmp_path / 'missing.toml'}"),
        ("bag export -o onto a file", "cea_arm_bag", "bag", ["export", bag, "-o", existing], 2, 1,
         f"bag export: error: -o {existing}: exists and is not a folder"),
        ("bag plot -o onto a file", "cea_arm_bag", "bag", ["plot", bag, "-o", existing], 2, 1,
         f"bag plot: error: -o {existing}: exists and is not a folder"),
        ("bag missing input", "cea_arm_bag", "bag", ["info", tmp_path / "missing.mcap"], 2, 1,
         f"bag info: error: {tmp_path / 'missing.mcap'}: no such file"),
        ("rerun unknown option", "cea_arm_bringup", "rerun", [bag, "--bogus"], 2, 2,
         "error: unrecognized arguments: --bogus"),
        ("rerun missing input", "cea_arm_bringup", "rerun", [tmp_path / "missing.mcap"], 2, 1,
         f"rerun: cannot re-run {tmp_path / 'missing.mcap'}: {tmp_path / 'missing.mcap'}: no such file"),
        ("rerun a value the controller refuses", "cea_arm_bringup", "rerun", [SAMPLE, "-p", "law:=pid"], 2, 1,
         "-p law: cea_arm_controller refuses it"),
        ("bag rerun (cea_arm_bringup's) missing input", "cea_arm_bag", "bag", ["rerun", tmp_path / "missing.mcap"],
         2, 1, f"rerun: cannot re-run {tmp_path / 'missing.mcap'}: {tmp_path / 'missing.mcap'}: no such file"),
    ]
    for package, exe, argv in (("cea_arm_bag", "bag", ["info", bag]), ("cea_arm_model", "urdf", []),
                               ("cea_arm_report", "reproduce", []), ("cea_arm_report", "beyond", [])):
        cases.append((f"{exe} unknown option", package, exe, [*argv, "--bogus"], 2, 2,
                      "error: unrecognized arguments: --bogus"))
    for exe in ("reproduce", "beyond"):  # the old names: one deprecation line first
        cases.append((f"cea_arm_model {exe} unknown option", "cea_arm_model", exe, ["--bogus"], 2, 3,
                      "error: unrecognized arguments: --bogus"))
    return cases


def _console_scripts() -> set:
    """(package, executable) of every console_scripts entry of the workspace's setup.py files
    (the installed package share holds no setup.py: read next to the sources of this test)."""
    import re
    from pathlib import Path

    src = Path(__file__).resolve().parents[2]
    found = set()
    for setup_py in sorted(src.glob("*/setup.py")):
        block = re.search(r'"console_scripts":\s*\[(.*?)\]', setup_py.read_text(), re.S)
        found |= {(setup_py.parent.name, exe) for exe in re.findall(r'"(\w+)\s*=', block.group(1) if block else "")}
    return found


@pytest.mark.timeout(180)
def test_every_bad_command_line_is_one_line_without_traceback(tmp_path, ros_domain_id):
    """Each executable of the packages' console_scripts, each mistake: its exit status, the error in
    one line (argparse: a one-line usage and the error), never a traceback; run a few at a time."""
    from concurrent.futures import ThreadPoolExecutor

    cases = _bad_command_lines(tmp_path)
    assert {(pkg, exe) for _name, pkg, exe, *_ in cases} == _console_scripts(), "an executable without a case"
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    with ThreadPoolExecutor(WORKERS) as pool:
        results = list(pool.map(lambda case: _run(case[1], case[2], case[3], cwd, ros_domain_id), cases))
    wrong = []
    for (name, _pkg, _exe, _argv, status, n_lines, words), res in zip(cases, results):
        output = (res.stdout + res.stderr).strip().splitlines()
        if res.returncode != status or len(output) != n_lines or words not in output[-1] or "Traceback" in res.stderr:
            wrong.append(f"{name}: exit {res.returncode} (expected {status}), {len(output)} lines "
                         f"(expected {n_lines}, the last with {words!r}):\n    " + "\n    ".join(output[-15:]))
    assert not wrong, "\n".join(wrong)
    assert list(cwd.iterdir()) == [], "a refused command line left files behind"
    assert not (tmp_path / "typo").exists(), "the recorder or urdf created the typo'd folder"


def _node_specs() -> dict:
    """Every node's ParameterSpec, by executable."""
    from cea_arm_bag.recorder import PARAMETERS as recorder
    from cea_arm_bag.replay import PARAMETERS as replay
    from cea_arm_bringup.arm_markers import PARAMETERS as arm_markers
    from cea_arm_control.controller_node import parameter_spec as controller
    from cea_arm_model import load_params
    from cea_arm_planner.planner_node import parameter_spec as planner
    from cea_arm_sim.sim_node import parameter_spec as sim

    arm = load_params()
    return {"sim": sim(arm), "controller": controller(arm), "planner": planner(), "recorder": recorder,
            "replay": replay, "arm_markers": arm_markers}


def test_every_declared_range_is_the_range_enforced():
    """What ``ros2 param describe`` and --help declare (``Param.constraint``) is what ``check`` lets
    through: each end of a declared range is accepted unless declared open, and a value past it
    refused; a validator's stated rule (``> 0``, ``>= 0``) holds at its bound."""
    from cea_arm_ros.parameters import ParameterError

    def accepted(spec, name, value) -> bool:
        try:
            spec.check(name, value)
            return True
        except ParameterError:
            return False

    wrong = []
    for node, spec in _node_specs().items():
        for p in spec:
            if p.range is not None:
                lo, hi = (p.type(v) for v in p.range)
                step = 1 if p.type is int else max(abs(hi - lo) * 1e-9, 1e-12)
                if accepted(spec, p.name, lo) is getattr(p, "open_low", False) or not accepted(spec, p.name, hi) \
                        or accepted(spec, p.name, lo - step) or accepted(spec, p.name, hi + step):
                    wrong.append(f"{node}.{p.name}: declared {p.descriptor().additional_constraints}")
            rule = getattr(p.validator, "rule", "")
            if rule in ("> 0", ">= 0") and p.type in (int, float):
                if accepted(spec, p.name, p.type(0)) is (rule == "> 0"):
                    wrong.append(f"{node}.{p.name}: declared {p.descriptor().additional_constraints}, 0 "
                                 f"{'accepted' if rule == '> 0' else 'refused'}")
    assert not wrong, "\n".join(wrong)
