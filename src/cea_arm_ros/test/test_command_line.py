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
