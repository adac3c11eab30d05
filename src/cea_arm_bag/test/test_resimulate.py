"""``bag resimulate BAG``: the recorded torques through the simulator core, every state compared."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bag_helpers import run_bag  # noqa: E402
from cea_arm_bag.testing import copy_bag  # noqa: E402
from cea_arm_bag.reader import BagReader  # noqa: E402
from cea_arm_bag.resimulate import resimulate  # noqa: E402
from cea_arm_bag.run_data import load_run  # noqa: E402
from cea_arm_model import load_params  # noqa: E402
from cea_arm_model.params import params_digest  # noqa: E402

SAMPLE = Path(__file__).resolve().parents[3] / "bags" / "sample_demo.mcap"
PARAMETERS = "/cea_arm_sim/run_parameters"
ARM = load_params()
#: The joint_states message whose applied torque a test changes.
CHANGED = 1500


def _states():
    with BagReader(SAMPLE) as bag:
        return load_run(bag, ARM.joint_names)["joint_states"]


def _with_record(tmp_path, **changes) -> Path:
    """The sample with its run-parameters record changed."""
    def change(name, k, data):
        if name != PARAMETERS:
            return data
        from rclpy.serialization import deserialize_message, serialize_message
        from std_msgs.msg import String

        record = json.loads(deserialize_message(data, String).data)
        record.update(changes)
        return serialize_message(String(data=json.dumps(record)))
    path = tmp_path / f"record_{'_'.join(changes)}.mcap"
    copy_bag(SAMPLE, path, {}, transform=change)
    return path


def test_the_sample_run_resimulates_bit_for_bit():
    result = resimulate(SAMPLE)
    states = _states()
    assert result.identical and result.first_divergence is None
    assert result.periods == len(np.unique(np.round(states.t * 1e9))) - 1 and result.periods > 4000
    assert np.all(result.largest_position == 0.0) and np.all(result.largest_velocity == 0.0)
    assert result.record["model_sha256"] == params_digest() and result.record["mode"] == "lockstep"
    res = run_bag("resimulate", SAMPLE)
    assert res.returncode == 0 and "IDENTICAL" in res.stdout, res.stdout + res.stderr


def test_one_changed_torque_diverges_at_its_period(tmp_path):
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    def change(name, k, data):
        if name != "/joint_states" or k != CHANGED:
            return data
        msg = deserialize_message(data, JointState)
        effort = list(msg.effort)
        effort[1] += 1.0
        msg.effort = effort
        return serialize_message(msg)
    path = tmp_path / "changed_torque.mcap"
    copy_bag(SAMPLE, path, {}, transform=change)
    with BagReader(SAMPLE) as bag:
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in bag.deserialized("/joint_states")]
    result = resimulate(path)
    assert not result.identical and abs(result.first_divergence - stamps[CHANGED]) < 1e-9
    assert result.largest_position.max() > 0
    res = run_bag("resimulate", path)
    assert res.returncode == 1 and "DIFFER from" in res.stdout, res.stdout + res.stderr


def test_bags_it_cannot_resimulate_are_refused_in_one_line(tmp_path):
    no_record = tmp_path / "no_record.mcap"
    with BagReader(SAMPLE) as bag:
        others = {t for t in bag.topics if t != PARAMETERS}
    copy_bag(SAMPLE, no_record, {}, only=others)
    gap = tmp_path / "gap.mcap"
    copy_bag(SAMPLE, gap, {}, keep=lambda name, k: name != "/joint_states" or k not in (2000, 2001))
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(SAMPLE.read_bytes()[: SAMPLE.stat().st_size // 2])
    cases = [
        (no_record, "were not recorded"),
        (_with_record(tmp_path, model_sha256="0" * 64), "another model file"),
        (_with_record(tmp_path, joint_names=[f"wrist{k}" for k in range(6)]), "another robot's joints"),
        (_with_record(tmp_path, physics_step="fast"), "physics_step missing or not a float"),
        (gap, "jumps from"),
        (truncated, "truncated"),
        (tmp_path / "missing.mcap", "missing.mcap"),
    ]
    for path, words in cases:
        res = run_bag("resimulate", path)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and words in lines[0] and "Traceback" not in res.stderr, \
            (path.name, res.stdout, res.stderr)
