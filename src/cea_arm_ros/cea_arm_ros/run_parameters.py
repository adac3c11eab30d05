"""What a run was simulated with: the simulator's ``~/run_parameters`` (std_msgs/String, JSON).

The simulator publishes it once it is built (latched, ``qos.RUN_PARAMETERS``), so every bag
the recorder makes holds it: the model file's SHA-256 (``cea_arm_model.params.params_digest``),
the joint names, the mode, the physics step [s], the publish rate [Hz], the payload (mass [kg],
position [m] in the tool frame), the initial state [rad, rad/s] and the torque limits [N m].
``bag resimulate`` reads it back (``decode``) to re-run the recorded torques through the same
simulator core.
"""

from __future__ import annotations

import json
import math

#: The topic, relative to the simulator's node (``/cea_arm_sim/run_parameters``, or under its namespace).
TOPIC = "~/run_parameters"
#: The record's keys and the kind of value each holds.
FIELDS = {"model_sha256": str, "joint_names": list, "mode": str, "physics_step": float, "publish_rate": float,
          "payload_mass": float, "payload_position": list, "initial_positions": list, "initial_velocities": list,
          "torque_limits": list}
VERSION = 1


def encode(values: dict) -> str:
    """The JSON text of ``values`` (every key of FIELDS), with the format's version."""
    missing = [k for k in FIELDS if k not in values]
    if missing:
        raise ValueError(f"run parameters: missing {', '.join(missing)}")
    return json.dumps({"version": VERSION, **{k: values[k] for k in FIELDS}}, sort_keys=True)


def decode(text: str) -> dict:
    """The record in ``text``; ValueError naming what is wrong (not JSON, another version, a key
    missing or of the wrong kind, a number that is not finite)."""
    try:
        record = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"run parameters: not JSON ({err})") from None
    if not isinstance(record, dict) or record.get("version") != VERSION:
        raise ValueError(f"run parameters: expected version {VERSION}, got {record.get('version') if isinstance(record, dict) else record!r}")
    for key, kind in FIELDS.items():
        value = record.get(key)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = record[key] = float(value)
        if not isinstance(value, kind):
            raise ValueError(f"run parameters: {key} missing or not a {kind.__name__}")
        numbers = [value] if kind is float else value if kind is list and key != "joint_names" else []
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in numbers):
            raise ValueError(f"run parameters: {key} holds a value that is not a finite number")
    return record
