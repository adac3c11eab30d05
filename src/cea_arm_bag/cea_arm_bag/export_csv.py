"""One CSV file per topic: log/publish time [ns] then every field of the message, flattened."""

from __future__ import annotations

import csv
from pathlib import Path

from .reader import BagReader
from .types import deserialize


def flatten(msg, prefix: str = "") -> dict:
    """``{'header.stamp.sec': ..., 'position.0': ...}`` of a ROS message (arrays by index)."""
    out = {}
    if hasattr(msg, "get_fields_and_field_types"):
        for field in msg.get_fields_and_field_types():
            out.update(flatten(getattr(msg, field), f"{prefix}{field}."))
        return out
    if isinstance(msg, (list, tuple)) or (hasattr(msg, "__len__") and hasattr(msg, "tolist")
                                          and not isinstance(msg, (str, bytes))):
        for i, item in enumerate(list(msg)):
            out.update(flatten(item, f"{prefix}{i}."))
        return out
    out[prefix.rstrip(".")] = msg.item() if hasattr(msg, "item") else msg
    return out


def topic_file_name(topic: str) -> str:
    """``/arm1/joint_states`` -> ``arm1__joint_states.csv``."""
    return topic.strip("/").replace("/", "__") + ".csv"


def export_topics(bag: BagReader, out_dir, topics=None) -> dict[str, tuple[Path, int]]:
    """Write the CSVs; returns ``{topic: (path, rows)}``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    for topic in sorted(topics or bag.topics):
        type_name = bag.topics[topic].type_name
        rows = []
        columns: dict[str, None] = {}
        for _t, log_time, publish_time, data in bag.messages([topic]):
            row = {"log_time_ns": log_time, "publish_time_ns": publish_time}
            row.update(flatten(deserialize(data, type_name)))
            columns.update(dict.fromkeys(row))
            rows.append(row)
        path = out_dir / topic_file_name(topic)
        with open(path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(columns))
            writer.writeheader()
            writer.writerows(rows)
        written[topic] = (path, len(rows))
    return written
