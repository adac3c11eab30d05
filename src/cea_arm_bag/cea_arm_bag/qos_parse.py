"""Read an ``offered_qos_profiles`` string (rosbag2's YAML) back into a list of ordered maps."""

from __future__ import annotations

import yaml


def parse_offered_qos(text: str) -> list:
    """The profiles as a list of dicts ([] for '' or '[]'); raises ValueError on bad YAML."""
    if not text.strip() or text.strip() == "[]":
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f"offered_qos_profiles: not valid YAML ({err})") from err
    if not isinstance(data, list):
        raise ValueError(f"offered_qos_profiles: expected a YAML sequence, got {type(data).__name__}")
    return data
