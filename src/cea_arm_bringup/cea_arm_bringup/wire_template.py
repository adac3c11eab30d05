"""A message's serialized bytes, rewritten in place: publish a message of fixed structure
at a steady rate without converting it from Python each time.

rclpy turns a Python message into its serialized form field by field, one Python object
per ``Point``: for a MarkerArray of a few hundred points that is about a millisecond per
message. ``WireTemplate`` serializes the message once with the middleware's own serializer
(``rclpy.serialization.serialize_message``) and finds where each numeric field that will
change lies in those bytes: it serializes the message once more with a distinct sentinel
value in each of those fields and looks for each sentinel's bytes (exactly one occurrence
each, or it refuses). New values are then written there with numpy. The bytes equal
``serialize_message`` of the message holding those values, as long as the structure
(sequence lengths, strings, the other fields) stays the same: make a new template when it
changes. Publishers take the bytes as they are (``Publisher.publish(bytes)``).
"""

from __future__ import annotations

import numpy as np

#: Field kinds a slot can hold: numpy little-endian dtype of each (CDR primitives).
DTYPES = {"float64": np.dtype("<f8"), "float32": np.dtype("<f4"), "int32": np.dtype("<i4"),
          "uint32": np.dtype("<u4")}


def _sentinels(kind: str, first: int, n: int, attempt: int) -> np.ndarray:
    """n distinct values of ``kind`` unlikely in a message (huge negative floats, high ints)."""
    k = np.arange(first, first + n, dtype=np.int64) + 1
    if kind == "float64":
        return -(1.0 + k * 2.0 ** -40) * 2.0 ** (900 + attempt)
    if kind == "float32":
        return (-(1.0 + k * 2.0 ** -20) * 2.0 ** (100 + attempt)).astype(np.float32)
    base = 0x3C000000 if kind == "int32" else 0xC3000000
    return (base + 0x00400000 * attempt + k).astype(DTYPES[kind])


class WireTemplate:
    """The serialized bytes of ``msg`` with writable slots.

    ``slots``: {name: (kind, fields)}, ``kind`` a key of DTYPES and ``fields`` a list of
    (object, attribute) pairs inside ``msg`` (each a distinct field), in the order of the
    values ``fill`` takes. ``msg`` is left as it was. Raises ValueError if a field cannot be
    found in the bytes (it is not serialized, or a value of the message looks like a sentinel).
    """

    def __init__(self, msg, slots: dict):
        from rclpy.serialization import serialize_message

        self._kinds = {name: kind for name, (kind, _) in slots.items()}
        fields = [(name, obj, attr) for name, (_, pairs) in slots.items() for obj, attr in pairs]
        saved = [getattr(obj, attr) for _, obj, attr in fields]
        try:
            for attempt in range(4):
                offsets = self._locate(msg, slots, serialize_message, attempt)
                if offsets is not None:
                    break
            else:
                raise ValueError(f"{type(msg).__name__}: some slot fields are not found once in the serialized "
                                 "message (not serialized, or shared by two places)")
        finally:
            for (_, obj, attr), value in zip(fields, saved):
                setattr(obj, attr, value)
        self._offsets = offsets
        self._buffer = bytearray(serialize_message(msg))
        self._bytes = np.frombuffer(self._buffer, dtype=np.uint8)
        self._columns = {size: np.arange(size) for size in {DTYPES[k].itemsize for k in self._kinds.values()}}

    @staticmethod
    def _locate(msg, slots, serialize, attempt):
        """{name: byte offsets (n,)} of every slot field, or None if a sentinel is not found exactly once."""
        values = {}
        first = 0
        for name, (kind, pairs) in slots.items():
            values[name] = _sentinels(kind, first, len(pairs), attempt)
            first += len(pairs)
            for (obj, attr), value in zip(pairs, values[name].tolist()):
                setattr(obj, attr, value)
        data = serialize(msg)
        offsets = {}
        for name, (kind, _) in slots.items():
            found = []
            for pattern in values[name].astype(DTYPES[kind]).view(np.uint8).reshape(len(values[name]), -1):
                pattern = pattern.tobytes()
                at = data.find(pattern)
                if at < 0 or data.find(pattern, at + 1) >= 0:
                    return None
                found.append(at)
            offsets[name] = np.asarray(found, dtype=np.int64)
        return offsets

    def fill(self, name: str, values) -> None:
        """Write ``values`` (as many as the slot's fields, any shape) into slot ``name``."""
        dtype = DTYPES[self._kinds[name]]
        offsets = self._offsets[name]
        flat = np.ascontiguousarray(values, dtype=dtype).reshape(-1)
        if flat.size != offsets.size:
            raise ValueError(f"slot {name}: expected {offsets.size} values, got {flat.size}")
        self._bytes[offsets[:, None] + self._columns[dtype.itemsize]] = flat.view(np.uint8).reshape(offsets.size, -1)

    def tobytes(self) -> bytes:
        """The serialized message as it stands now."""
        return bytes(self._buffer)
