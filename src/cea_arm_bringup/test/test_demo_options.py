"""The demo's --law and --payload options: parsing, refusals, and the parameter file they become."""

import pytest
import yaml

from cea_arm_bringup.demo import build_parser
from cea_arm_bringup.demo_stack import RECORDER_NODE, SIM_NODE, STACK_PARAMETERS_KEY, demo_sections, write_stack_parameters
from cea_arm_control.controller_node import parameter_spec as controller_spec
from cea_arm_model import load_params
from cea_arm_planner.planner_node import parameter_spec as planner_spec
from cea_arm_sim.sim_node import parameter_spec as sim_spec


HEADING = "cea_arm_bringup's config/stack.yaml (package share) with the demo's --law and --payload"


def _demo_file(tmp_path, args):
    return write_stack_parameters(tmp_path / "stack.yaml", demo_sections(args.law, args.payload, args.payload_position),
                                  HEADING)


def test_defaults_are_the_reports_law_and_no_payload():
    args = build_parser().parse_args([])
    assert args.law == "pd_gravity" and args.payload == 0.0 and args.payload_position == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("argv, words", [
    (["--law", "pid"], "invalid choice: 'pid'"),
    (["--payload", "-1"], "must be a finite mass >= 0 kg, got -1"),
    (["--payload", "nan"], "must be a finite mass >= 0 kg, got nan"),
    (["--payload", "heavy"], "not a number of kg"),
])
def test_bad_options_are_refused(capsys, argv, words):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(argv)
    assert exc.value.code == 2 and words in capsys.readouterr().err


def test_the_options_become_a_stack_parameter_file_the_nodes_accept(tmp_path):
    args = build_parser().parse_args(["--law", "computed_torque", "--payload", "2.5",
                                      "--payload-position", "0", "0.1", "0"])
    path = _demo_file(tmp_path, args)
    doc = yaml.safe_load(path.read_text())
    shared, sim = doc["/**"]["ros__parameters"], doc[SIM_NODE]["ros__parameters"]
    assert shared["law"] == "computed_torque"
    assert sim["payload_mass"] == 2.5 and sim["payload_position"] == [0.0, 0.1, 0.0]
    arm = load_params()
    controller_spec(arm).check("law", shared["law"])
    planner_spec().check("law", shared["law"])
    for name, value in sim.items():
        sim_spec(arm).check(name, value)
    # The recorder writes what the stack ran with into the bag (custom data), for `rerun`.
    import json

    from cea_arm_bag.recorder import PARAMETERS as recorder_spec, custom_data

    entries = doc[RECORDER_NODE]["ros__parameters"]["custom_data"]
    recorded = json.loads(custom_data(recorder_spec.check("custom_data", entries))[STACK_PARAMETERS_KEY])
    assert recorded["/**"] == shared and recorded[SIM_NODE] == sim and RECORDER_NODE not in recorded


def test_the_parameter_file_names_its_source_without_the_install_path(tmp_path):
    # The run's folder records the parameters; the install's absolute path would only tie it to
    # this machine (and put a path outside the repository into bags/ of a checkout).
    from ament_index_python.packages import get_package_share_directory

    args = build_parser().parse_args([])
    text = _demo_file(tmp_path, args).read_text()
    assert get_package_share_directory("cea_arm_bringup") not in text
    assert text.splitlines()[0] == f"# {HEADING}"


def test_two_runs_of_one_second_get_a_bag_and_a_folder_each(tmp_path, monkeypatch):
    import datetime as real

    from cea_arm_bringup import demo_stack

    class _Frozen(real.datetime):
        @classmethod
        def now(cls, tz=None):
            return cls(2026, 12, 23, 22, 30, 5)

    monkeypatch.setattr(demo_stack, "datetime", _Frozen)
    first = demo_stack.run_paths(tmp_path / "bags", "demo")
    second = demo_stack.run_paths(tmp_path / "bags", "demo")
    assert first == (tmp_path / "bags" / "demo_20261223_223005.mcap", tmp_path / "bags" / "demo_20261223_223005")
    assert second == (tmp_path / "bags" / "demo_20261223_223005_1.mcap", tmp_path / "bags" / "demo_20261223_223005_1")
    assert first[1].is_dir() and second[1].is_dir() and not first[0].exists()


def test_the_namespace_is_the_one_the_ros_arguments_give():
    from cea_arm_bringup.demo_stack import namespace_of

    assert namespace_of([]) == "/"
    assert namespace_of(["-r", "__ns:=/arm1", "-p", "x:=1"]) == "/arm1"
    assert namespace_of(["-r", "__ns:="]) == "/"
