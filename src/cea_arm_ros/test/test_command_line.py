"""node_main.command_line and help_text: the shared --help and argument check of the node mains."""

import pytest

from cea_arm_ros import node_main
from cea_arm_ros.parameters import Param, ParameterSpec

SPEC = ParameterSpec(Param("rate", float, 2.0, "speed factor", range=(0.0, 10.0)),
                     Param("topics", list[str], [""], "topics to replay", read_only=True))
DOC = """Node ``demo``: does one thing.

Details for developers only."""


def test_help_lists_usage_first_paragraph_and_parameters(capsys):
    with pytest.raises(SystemExit) as done:
        node_main.command_line(["prog", "--help", "--ros-args", "-p", "rate:=1.0"], "prog [--ros-args ...]", DOC, SPEC)
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: prog [--ros-args ...]\n\nNode ``demo``: does one thing.\n")
    assert "Details for developers" not in out
    assert "  rate (float, default 2.0, in [0, 10])\n      speed factor" in out
    assert "  topics (list[str], default ['']) (read-only)" in out


def test_arguments_outside_ros_args_are_counted(capsys):
    args = ["prog", "bag.mcap", "--ros-args", "-p", "rate:=2.0", "-r", "__ns:=/arm1"]
    assert node_main.command_line(args, "prog BAG", DOC, SPEC, positional=1) == ["bag.mcap"]
    assert node_main.command_line(["prog", "--ros-args", "-p", "x:=1"], "prog", DOC) == []
    for bad, words in ((["prog", "a", "b"], "expected 1 argument(s), got ['a', 'b']"),
                       (["prog"], "expected 1 argument(s), got []"),
                       (["prog", "a", "--verbose"], "unknown option --verbose")):
        with pytest.raises(SystemExit) as done:
            node_main.command_line(bad, "prog BAG", DOC, SPEC, positional=1)
        assert done.value.code == node_main.EXIT_USAGE
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("usage: prog BAG (") and words in err[0], err


def test_options_a_node_allows_are_returned_and_others_refused(capsys):
    flags = ("--exit-on-conflict",)
    assert node_main.command_line(["prog", "--exit-on-conflict", "--ros-args", "-p", "rate:=2.0"], "prog", DOC,
                                  SPEC, flags=flags) == ["--exit-on-conflict"]
    assert node_main.command_line(["prog", "bag.mcap", "--exit-on-conflict"], "prog BAG", DOC, SPEC, positional=1,
                                  flags=flags) == ["bag.mcap", "--exit-on-conflict"]
    with pytest.raises(SystemExit) as done:
        node_main.command_line(["prog", "--exit-on-conflicts"], "prog", DOC, SPEC, flags=flags)
    assert done.value.code == node_main.EXIT_USAGE
    assert "unknown option --exit-on-conflicts" in capsys.readouterr().err


def test_ros_arguments_rcl_cannot_parse_are_one_line_and_exit_1(capsys, tmp_path):
    malformed = tmp_path / "malformed.yaml"
    malformed.write_text("a: [b\n")
    for ros_args, words in (
            (["--params-file", str(tmp_path / "missing.yaml")], f"--params-file {tmp_path / 'missing.yaml'}: no such file"),
            (["--params-file", str(tmp_path)], f"--params-file {tmp_path}: is a folder"),
            (["--params-file", str(malformed)],
             f"Couldn't parse params file: '--params-file {malformed}'. Error: Sequences can only be values and not "
             "keys in params. Error at line 1"),
            (["-p"], "Couldn't parse trailing -p flag. No parameter override rule found."),
            (["-p", "rate:=1.0", "--params-file"], "Couldn't parse trailing --params-file flag. No file path provided.")):
        with pytest.raises(SystemExit) as done:
            node_main.command_line(["prog", "--ros-args", *ros_args], "prog [--ros-args ...]", DOC, SPEC)
        assert done.value.code == node_main.EXIT_ROS_ARGS == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"prog: invalid ROS arguments: {words}"], err
