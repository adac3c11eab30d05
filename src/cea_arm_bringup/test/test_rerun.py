"""``rerun BAG``: the sample run's goals again on a new lockstep stack, with and without a change.

The sample bag is a demo run, held at each goal (``held_run``), so a rerun with its parameters
is the same run: it compares equal within 0 (``bag compare``). With a 3 kg payload the rest
before the first motion is the payload sweep's (``cea_arm_report.beyond.hold_equilibrium``,
the sag ``beyond`` reports) and the first motion's tracking error is the model's closed loop
(``cea_arm_report.tracking.simulate_tracking``) of the recorded plan from the recorded state.
Bags it cannot re-run and changes it cannot make are refused in one line, exit 2.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest

from cea_arm_bag.compare import EXACT, compare_bags, report_lines
from cea_arm_bag.reader import BagReader
from cea_arm_bag.run_data import load_plans, load_run, stamps_ns
from cea_arm_bag.testing import copy_bag
from cea_arm_model import load_params, quintic
from cea_arm_model.constants import CONTROL_PERIOD
from cea_arm_model.payload import with_payload

SAMPLE = Path(__file__).resolve().parents[3] / "bags" / "sample_demo.mcap"
ARM = load_params()
MS = 1_000_000
SAG_TOLERANCE = 1e-6  # [rad], the controller tests' tolerance on the hold's rest
ERROR_TOLERANCE = 1e-9  # [rad], real nodes against the model's closed loop (test_controller_laws)
SETTLE = 0.3  # [s] of the first motion's aftermath compared


def _rerun(processes, tmp_path, *args, bag=SAMPLE):
    out = tmp_path / "reruns"
    proc = processes.start("cea_arm_bringup", "rerun", [str(bag), "--bag-dir", str(out), *args])
    code = proc.popen.wait(timeout=240)
    made = sorted(out.glob("rerun_*.mcap"))
    return code, proc.log_text(), made[-1] if made else None


def _agree(a, b):
    return compare_bags(a, b, ARM.joint_names, ARM.torque_limit, EXACT)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_rerun_with_the_runs_parameters_is_the_same_run_bit_for_bit(processes, tmp_path):
    """Through ``bag resimulate --closed-loop`` (a rerun without changes, expected identical),
    on a copy of the sample: the new bag goes beside it."""
    import hashlib
    import shutil

    copy = tmp_path / SAMPLE.name
    shutil.copyfile(SAMPLE, copy)
    proc = processes.start("cea_arm_bag", "bag", ["resimulate", "--closed-loop", str(copy)])
    code, log = proc.popen.wait(timeout=240), proc.log_text()
    made = sorted(tmp_path.glob("rerun_*.mcap"))
    assert code == 0 and len(made) == 1 and "AGREE" in log, log[-4000:]
    comparison = _agree(SAMPLE, made[0])
    assert comparison.agrees, "\n".join(report_lines(comparison, ARM.joint_names))
    with BagReader(made[0]) as new, BagReader(SAMPLE) as old:
        custom, sample_custom = new.custom_data, old.custom_data
        assert set(new.topics) >= {"/joint_states", "/tracking_error", "/effort_commands", "/planned_trajectory",
                                   "/planner_status", "/joint_goal", "/cartesian_goal", "/cea_arm_sim/run_parameters"}
    assert custom["rerun_of"] == SAMPLE.name and custom["rerun_changes"] == ""
    assert custom["rerun_of_sha256"] == hashlib.sha256(SAMPLE.read_bytes()).hexdigest()
    assert json.loads(custom["stack_parameters"])["/**"] == json.loads(sample_custom["stack_parameters"])["/**"]
    assert "planned from the state at" in log and "rerun done" in log


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_rerun_with_a_3_kg_payload_rests_and_tracks_as_the_payload_model_predicts(processes, tmp_path):
    from cea_arm_report.beyond import designed_gains, hold_equilibrium, scenario_run
    from cea_arm_report.scenario import load_report_scenario
    from cea_arm_report.tracking import simulate_tracking

    mass, law = 3.0, "pd_gravity"
    code, log, bag = _rerun(processes, tmp_path, "-p", f"payload_mass:={mass}")
    assert code == 0 and bag is not None, log[-4000:]
    with BagReader(bag) as reader:
        assert reader.custom_data["rerun_changes"] == f"payload_mass:={mass}"
        assert json.loads(reader.custom_data["stack_parameters"])["cea_arm_sim"]["payload_mass"] == mass
        run, plans = load_run(reader, ARM.joint_names), load_plans(reader, ARM.joint_names)
    states, errors = run["joint_states"], run["tracking_error"]
    stamps, error_stamps = stamps_ns(states.t), stamps_ns(errors.t)

    # The first goal was planned from the arm at rest under the payload: the hold's equilibrium.
    plan = plans[0]
    planned_from = np.nonzero((states.position == plan.positions[0]).all(axis=1))[0]
    assert len(planned_from), "the first plan starts from no recorded state"
    sent = stamps[planned_from[-1]]
    kp, kd = designed_gains(ARM, law)
    plant = with_payload(ARM, mass, (0.0, 0.0, 0.0))
    rest = hold_equilibrium(ARM, plant, law, kp, kd, load_report_scenario().q_di)
    np.testing.assert_allclose(plan.positions[0], rest, atol=SAG_TOLERANCE)
    assert np.abs(rest - load_report_scenario().q_di).max() > 1e-3  # the payload does sag the arm

    # Its motion, taken over one period later, tracks as the model's closed loop of that plan.
    take = int(np.nonzero(stamps == sent + MS)[0][0])
    model = simulate_tracking(ARM, functools.partial(quintic, plan.positions[0], plan.positions[-1], plan.duration),
                              kp, kd, t_final=plan.duration, t_end=plan.duration + SETTLE,
                              control_period=CONTROL_PERIOD, physics_step=1e-4, q0=states.position[take],
                              qdot0=states.velocity[take], law=law, plant=plant, hard_stops=True)
    n = int(round((plan.duration + SETTLE) / CONTROL_PERIOD))
    rows = [int(np.nonzero(error_stamps == sent + MS + k * MS)[0][0]) for k in range(n + 1)]
    real = errors.position[rows]
    expected = model.error[np.arange(n + 1) * int(round(CONTROL_PERIOD / 1e-4))]
    worst = np.abs(real - expected).max()
    sweep = scenario_run(ARM, law, mass).max_abs_error
    print(f"3 kg: first motion max |error| rerun {np.abs(real).max(axis=0).round(5)}, payload sweep (beyond, "
          f"from q_di) {sweep.round(5)}; rerun against the model's closed loop {worst:.2e} rad")
    assert worst < ERROR_TOLERANCE, f"the rerun's tracking error differs from the model's by {worst} rad"
    assert not _agree(SAMPLE, bag).agrees and "DIFFER" in log


def _with_record(tmp_path, name, **changes):
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import String

    def change(topic, _k, data):
        if topic != "/cea_arm_sim/run_parameters":
            return data
        record = json.loads(deserialize_message(data, String).data)
        record.update(changes)
        return serialize_message(String(data=json.dumps(record)))

    path = tmp_path / name
    copy_bag(SAMPLE, path, {}, transform=change)
    return path


def test_bags_it_cannot_rerun_and_changes_it_cannot_make_are_refused_in_one_line(tmp_path, capsys):
    from cea_arm_bringup import rerun

    with BagReader(SAMPLE) as bag:
        no_goals = tmp_path / "no_goals.mcap"
        copy_bag(SAMPLE, no_goals, {}, only={t for t in bag.topics if not t.endswith("_goal")})
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(SAMPLE.read_bytes()[: SAMPLE.stat().st_size // 2])
    cases = [
        ((no_goals,), "nothing to re-run"),
        ((_with_record(tmp_path, "model.mcap", model_sha256="0" * 64),), "another model file"),
        ((_with_record(tmp_path, "robot.mcap", joint_names=[f"wrist{k}" for k in range(6)]),), "another robot's joints"),
        ((truncated,), "truncated"),
        ((SAMPLE, "-p", "payload_mas:=3"), "payload_mas: no node of the stack declares it"),
        ((SAMPLE, "-p", "payload_mass:=-1"), "cea_arm_sim refuses it"),
        ((SAMPLE, "-p", "law:=pid"), "law: cea_arm_controller refuses it"),
        ((SAMPLE, "-p", "mode:=realtime"), "mode is the rerun's own"),
        ((SAMPLE, "-p", "law=computed_torque"), "expected NAME:=VALUE"),
    ]
    for args, words in cases:
        code = rerun.run(rerun.build_parser().parse_args([*map(str, args), "--bag-dir", str(tmp_path / "out")]))
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and words in lines[0] and not out, (args, out, err)
    assert not (tmp_path / "out").exists(), "a refused rerun made an output folder"
