"""Salvage a truncated or damaged MCAP bag into a new, complete one.

The input is scanned record by record from the start (opcode, length, body). Every chunk whose
bytes are all present and whose CRC matches gives its schemas, channels and messages; a chunk
that is cut off or fails its CRC is skipped (counted), and the scan stops at the first record
that is cut off or whose length cannot be right. Messages are rewritten unchanged (same data,
log and publish times, sequence) into a new file with a full summary and a ``rosbag2`` record.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk

from .errors import BagError
from .reader import MAGIC
from .writer import BagWriter


@dataclass
class RecoveryReport:
    """What ``recover_bag`` kept and dropped."""

    messages_kept: int = 0
    chunks_kept: int = 0
    chunks_dropped: int = 0
    messages_without_channel: int = 0
    stopped_at_byte: int = 0
    file_size: int = 0
    clean_end: bool = False


def _records(buffer: bytes, report: RecoveryReport):
    """``(opcode, body)`` of each complete top-level record after the magic."""
    pos = len(MAGIC)
    while pos + 9 <= len(buffer):
        opcode = buffer[pos]
        (length,) = struct.unpack_from("<Q", buffer, pos + 1)
        end = pos + 9 + length
        if end > len(buffer):
            break
        yield opcode, buffer[pos + 9:end]
        pos = end
        if opcode == Opcode.FOOTER:
            report.clean_end = True
            break
    report.stopped_at_byte = pos


def recover_bag(source, destination, *, compression: str = "zstd") -> RecoveryReport:
    """Copy every complete message of ``source`` into the new bag ``destination``."""
    source, destination = Path(source), Path(destination)
    if not source.is_file():
        raise BagError(f"{source}: no such file")
    buffer = source.read_bytes()
    if not buffer.startswith(MAGIC):
        raise BagError(f"{source}: not an MCAP file (bad magic bytes), nothing to recover")
    if source.resolve() == destination.resolve():
        raise BagError(f"{destination}: the output must be a new file, not the input")
    report = RecoveryReport(file_size=len(buffer))
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    out_ids: dict[int, int] = {}
    with BagWriter(destination, compression=compression) as writer:
        def handle(record) -> None:
            if isinstance(record, Schema):
                schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                channels.setdefault(record.id, record)
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                schema = schemas.get(channel.schema_id) if channel is not None else None
                if channel is None or schema is None:
                    report.messages_without_channel += 1
                    return
                if record.channel_id not in out_ids:
                    out_ids[record.channel_id] = writer.add_topic(
                        channel.topic, schema.name,
                        offered_qos_yaml=channel.metadata.get("offered_qos_profiles", "[]"),
                        type_hash=channel.metadata.get("topic_type_hash", ""),
                        definition=(schema.encoding, schema.data.decode(errors="replace")))
                writer.write(out_ids[record.channel_id], record.data, record.log_time,
                             record.publish_time, record.sequence)
                report.messages_kept += 1

        for opcode, body in _records(buffer, report):
            stream = ReadDataStream(_BytesReader(body))
            try:
                if opcode == Opcode.CHUNK:
                    chunk = Chunk.read(stream)
                    inner = breakup_chunk(chunk, validate_crc=True)
                elif opcode == Opcode.SCHEMA:
                    inner = [Schema.read(stream)]
                elif opcode == Opcode.CHANNEL:
                    inner = [Channel.read(stream)]
                elif opcode == Opcode.MESSAGE:
                    inner = [Message.read(stream, len(body))]
                else:
                    continue
            except Exception:  # noqa: BLE001 - any damage inside one record drops that record only
                if opcode == Opcode.CHUNK:
                    report.chunks_dropped += 1
                continue
            if opcode == Opcode.CHUNK:
                report.chunks_kept += 1
            for record in inner:
                handle(record)
    return report


class _BytesReader:
    """The minimal file-like ``read`` that ReadDataStream needs, over one bytes object."""

    def __init__(self, data: bytes):
        self._data = memoryview(data)
        self._pos = 0

    def read(self, size: int = -1) -> bytes:
        end = len(self._data) if size < 0 else min(len(self._data), self._pos + size)
        out = bytes(self._data[self._pos:end])
        self._pos = end
        return out
