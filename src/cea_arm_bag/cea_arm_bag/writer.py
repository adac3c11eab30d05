"""Write one rosbag2-compatible MCAP file (profile ``ros2``, ``ros2msg`` schemas, ``cdr``).

Layout, as rosbag2 Jazzy's MCAP plugin writes it: one schema per type (name
``pkg/msg/Type``, the concatenated definition, see msgdef.py); one channel per topic with
metadata ``offered_qos_profiles`` (qos.py) and ``topic_type_hash`` (``RIHS01_...``); messages
``cdr`` with ``log_time`` = receive time and ``publish_time`` = send time [ns]; chunked
(zstd, lz4 or none, with CRCs), message-indexed, and on close a ``rosbag2`` metadata record
(``serialized_metadata``: the bag's metadata YAML, version 9, ``ros_distro: jazzy``) and the
summary (schemas, channels, statistics, chunk/metadata indexes, summary offsets).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mcap.writer import CompressionType, Writer

from .errors import BagError, BagExistsError
from .msgdef import full_message_definition
from .qos_parse import parse_offered_qos
from .yaml_emit import dump_yaml

LIBRARY = "cea_arm_bag (python mcap 1.6.0), rosbag2_storage_mcap layout"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


@dataclass
class TopicRecord:
    """What the writer knows about one topic (channel)."""

    channel_id: int
    topic: str
    type_name: str
    offered_qos_yaml: str
    type_hash: str
    message_count: int = 0


class BagWriter:
    """A new MCAP bag at ``path`` (never an existing file); a context manager.

    ``compression``: ``zstd`` | ``lz4`` | ``none``; ``chunk_size``: bytes of messages per chunk;
    ``custom_data``: text keys and values for the metadata's ``custom_data`` (rosbag2's
    ``--custom-data``: what the run was, e.g. what it was re-run from).
    Call ``flush()`` periodically: it ends the chunk in progress and pushes it to the file, so
    a process killed later loses nothing written before.
    """

    def __init__(self, path, *, compression: str = "zstd", chunk_size: int = 1 << 20, custom_data=None):
        custom_data = dict(custom_data or {})
        if not all(isinstance(k, str) and k and isinstance(v, str) for k, v in custom_data.items()):
            raise ValueError(f"custom_data: expected non-empty text keys with text values, got {custom_data!r}")
        self.custom_data = custom_data
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression: expected one of {sorted(COMPRESSIONS)}, got '{compression}'")
        if int(chunk_size) < 1024:
            raise ValueError(f"chunk_size: must be >= 1024 bytes, got {chunk_size}")
        self.path = Path(path)
        self.compression = compression
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "xb")  # exclusive: never overwrite
        except FileExistsError as err:
            raise BagExistsError(f"{self.path}: file exists, refusing to overwrite it") from err
        except OSError as err:
            raise BagError(f"{self.path}: cannot create ({err.strerror or err})") from err
        self._writer = Writer(self._file, chunk_size=int(chunk_size), compression=COMPRESSIONS[compression])
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schema_ids: dict[str, int] = {}
        self.topics: dict[str, TopicRecord] = {}
        self._by_channel: dict[int, TopicRecord] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.message_count = 0
        self.closed = False

    def add_topic(self, topic: str, type_name: str, *, offered_qos_yaml: str = "[]", type_hash: str = "",
                  definition: tuple[str, str] | None = None) -> int:
        """Register ``topic`` of ``type_name``; returns its channel id (same id if already known)."""
        if topic in self.topics:
            return self.topics[topic].channel_id
        if type_name not in self._schema_ids:
            encoding, text = definition if definition is not None else full_message_definition(type_name)
            self._schema_ids[type_name] = self._writer.register_schema(
                name=type_name, encoding=encoding, data=text.encode())
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schema_ids[type_name],
            metadata={"offered_qos_profiles": offered_qos_yaml, "topic_type_hash": type_hash})
        record = TopicRecord(channel_id, topic, type_name, offered_qos_yaml, type_hash)
        self.topics[topic] = record
        self._by_channel[channel_id] = record
        return channel_id

    def write(self, channel_id: int, data: bytes, log_time: int, publish_time: int, sequence: int = 0) -> None:
        """Append one serialized (CDR) message; times in integer nanoseconds."""
        self._writer.add_message(channel_id=channel_id, log_time=int(log_time), data=data,
                                 publish_time=int(publish_time), sequence=int(sequence) & 0xFFFFFFFF)
        self._by_channel[channel_id].message_count += 1
        self.message_count += 1
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)

    def flush(self) -> None:
        """End the chunk in progress and hand everything written so far to the OS."""
        if not self.closed:
            self._writer.flush()

    def rosbag2_metadata_yaml(self) -> str:
        """The ``serialized_metadata`` YAML of rosbag2's ``BagMetadata`` (version 9)."""
        start = self.start_ns or 0
        duration = (self.end_ns - self.start_ns) if self.start_ns is not None else 0
        name = self.path.name
        info = {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.topic,
                        "type": t.type_name,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": parse_offered_qos(t.offered_qos_yaml),
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": t.message_count,
                }
                for t in self.topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [name],
            "files": [{
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": self.message_count,
            }],
            "custom_data": self.custom_data or None,
            "ros_distro": ROS_DISTRO,
        }
        return dump_yaml(info)

    def close(self) -> None:
        """Write the ``rosbag2`` metadata record, the summary and the footer; close the file."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.add_metadata("rosbag2", {"serialized_metadata": self.rosbag2_metadata_yaml()})
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

