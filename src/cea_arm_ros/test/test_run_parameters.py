"""The run-parameters record: what encode writes, decode reads back; what is wrong is named."""

import json

import pytest

from cea_arm_ros.run_parameters import FIELDS, decode, encode

RECORD = {"model_sha256": "ab" * 32, "joint_names": [f"joint{k}" for k in range(1, 7)], "mode": "lockstep",
          "physics_step": 1e-4, "publish_rate": 1000.0, "payload_mass": 0.0, "payload_position": [0.0, 0.0, 0.0],
          "initial_positions": [0.1] * 6, "initial_velocities": [0.0] * 6, "torque_limits": [500.0] * 6}


def test_round_trip():
    assert {k: v for k, v in decode(encode(RECORD)).items() if k != "version"} == RECORD
    assert decode(encode({**RECORD, "payload_mass": 3}))["payload_mass"] == 3.0   # an integer is a float


@pytest.mark.parametrize("text, words", [
    ("{", "not JSON"),
    (json.dumps({**RECORD, "version": 99}), "expected version 1, got 99"),
    (json.dumps({k: v for k, v in {**RECORD, "version": 1}.items() if k != "payload_mass"}), "payload_mass missing"),
    (json.dumps({**RECORD, "version": 1, "physics_step": "fast"}), "physics_step missing or not a float"),
    (json.dumps({**RECORD, "version": 1, "initial_positions": [0.0, None, 0, 0, 0, 0]}), "initial_positions holds"),
    (json.dumps({**RECORD, "version": 1}).replace("1000.0", "Infinity"), "publish_rate holds"),
])
def test_what_is_wrong_is_named(text, words):
    with pytest.raises(ValueError, match=words):
        decode(text)


def test_encode_needs_every_field():
    with pytest.raises(ValueError, match="missing mode"):
        encode({k: v for k, v in RECORD.items() if k != "mode"})
    assert set(FIELDS) == set(RECORD)
