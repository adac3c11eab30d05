"""Open an MCAP bag for reading, with one clear BagError for every way a file can be unreadable."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from .errors import BagError
from .types import deserialize

MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: its type, message count and channel metadata."""

    topic: str
    type_name: str
    message_count: int
    message_encoding: str
    metadata: dict


class BagReader:
    """An indexed MCAP bag (``with BagReader(path) as bag: ...``).

    Needs the summary section; a truncated file (no footer: killed while recording) gets a
    BagError that says "truncated: run `bag recover`".
    """

    def __init__(self, path, *, validate_crcs: bool = False):
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"{self.path}: no such file")
        if not self.path.is_file():
            raise BagError(f"{self.path}: not a file")
        try:
            self._file = open(self.path, "rb")
        except OSError as err:
            raise BagError(f"{self.path}: cannot open ({err.strerror or err})") from err
        try:
            self._open(validate_crcs)
        except BagError:
            self._file.close()
            raise
        except (McapError, ValueError, KeyError, EOFError, OSError, IndexError) as err:
            self._file.close()
            raise BagError(f"{self.path}: not a readable MCAP bag ({type(err).__name__}: {err})") from err

    def _open(self, validate_crcs: bool) -> None:
        head = self._file.read(len(MAGIC))
        if head != MAGIC:
            raise BagError(f"{self.path}: not an MCAP file (bad magic bytes)")
        self.size = self.path.stat().st_size
        if self.size < 2 * len(MAGIC) or self._tail() != MAGIC:
            # A closed MCAP file ends with its footer and the magic again; without them it was cut
            # (the recorder killed) or is still being written: its summary is missing.
            raise BagError(f"{self.path}: truncated ({self.size} bytes, no summary or footer: the recorder was "
                           "killed or is still writing): run `bag recover`")
        self._file.seek(0)
        self._reader = make_reader(self._file, validate_crcs=validate_crcs)
        self.header = self._reader.get_header()
        summary = self._reader.get_summary()
        if summary is None or summary.statistics is None:
            raise BagError(f"{self.path}: no summary section (truncated or still being written?); "
                           "try `bag recover`")
        self.summary = summary
        stats = summary.statistics
        self.message_count = stats.message_count
        self.start_ns = stats.message_start_time
        self.end_ns = stats.message_end_time
        self.topics: dict[str, TopicSummary] = {}
        for cid, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            if schema is None:
                raise BagError(f"{self.path}: channel {channel.topic} has no schema")
            self.topics[channel.topic] = TopicSummary(
                channel.topic, schema.name, stats.channel_message_counts.get(cid, 0),
                channel.message_encoding, dict(channel.metadata))
        self.rosbag2_metadata = self._read_rosbag2_metadata()

    def _tail(self) -> bytes:
        self._file.seek(self.size - len(MAGIC))
        return self._file.read(len(MAGIC))

    def _read_rosbag2_metadata(self) -> dict:
        for record in self._reader.iter_metadata():
            if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
                try:
                    data = yaml.safe_load(record.metadata["serialized_metadata"])
                except yaml.YAMLError:
                    return {}
                return data if isinstance(data, dict) else {}
        return {}

    @property
    def custom_data(self) -> dict:
        """The metadata's ``custom_data`` (text keys and values; empty when none)."""
        data = self.rosbag2_metadata.get("custom_data")
        return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns) if self.message_count else 0

    def messages(self, topics=None):
        """``(topic, log_time, publish_time, data)`` in log-time order, optionally only ``topics``."""
        try:
            for _schema, channel, message in self._reader.iter_messages(topics=topics, log_time_order=True):
                yield channel.topic, message.log_time, message.publish_time, message.data
        except (McapError, ValueError, KeyError, EOFError, OSError) as err:
            raise BagError(f"{self.path}: damaged data ({type(err).__name__}: {err}); try `bag recover`") from err

    def sequences(self, topic: str) -> list[int]:
        """The publication sequence numbers recorded for ``topic`` (MCAP ``sequence``; 0 where the
        recorder had none), in log-time order."""
        try:
            return [message.sequence for _s, _c, message in self._reader.iter_messages(topics=[topic],
                                                                                       log_time_order=True)]
        except (McapError, ValueError, KeyError, EOFError, OSError) as err:
            raise BagError(f"{self.path}: damaged data ({type(err).__name__}: {err}); try `bag recover`") from err

    def deserialized(self, topic: str):
        """``(log_time, message object)`` of one topic, in log-time order."""
        if topic not in self.topics:
            raise BagError(f"{self.path}: no topic '{topic}' (has: {', '.join(sorted(self.topics))})")
        type_name = self.topics[topic].type_name
        for _t, log_time, _p, data in self.messages([topic]):
            yield log_time, deserialize(data, type_name)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
