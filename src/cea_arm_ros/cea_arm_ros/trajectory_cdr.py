"""A serialized ``trajectory_msgs/JointTrajectory`` (CDR bytes) read into numpy arrays, vectorised.

rclpy's ``deserialize_message`` builds one Python object per point and per field: for a
100,000-point trajectory that is seconds of CPU with the GIL held, on whichever thread
does it. Here the bytes are read where they lie: the header, the joint names and the
first two points are walked one field at a time (CDR alignment rules, XCDR1 as ROS 2
writes it: 4-byte encapsulation header, then each primitive aligned to its size from the
start of the payload; an empty sequence has no padding); when every point gives the same
number of values per field, all points share one of at most two layouts (two when the
points' size is not a multiple of 8 bytes, so their alignment alternates), and each field
of all points is one strided numpy view of the buffer. The counts of every point are
checked against that layout before any value is read; a trajectory whose points differ
is read point by point (``points``), for the validation to say which point is wrong.

Times in integer nanoseconds, values as the message holds them (per point, in its
``joint_names`` order). No rclpy import.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The per-point sequences of JointTrajectoryPoint, in their CDR order.
POINT_FIELDS = ("positions", "velocities", "accelerations", "effort")
#: Points copied per numpy call: each call holds the GIL for well under a millisecond, so
#: reading a long trajectory on one thread does not keep another (a 1 kHz loop) waiting.
COPY_BLOCK = 8192
#: Encapsulation identifiers of plain CDR (XCDR1): big and little endian.
_ENCAPSULATIONS = {b"\x00\x00": ">", b"\x00\x01": "<"}


class TrajectoryCdrError(ValueError):
    """Bytes that are not a JointTrajectory this reader can read; the message says where."""


class TooManyPoints(TrajectoryCdrError):
    """More points than the caller's limit (``n_points``, ``limit``), found before reading them."""

    def __init__(self, n_points: int, limit: int):
        super().__init__(f"{n_points} points, more than the limit of {limit}")
        self.n_points, self.limit = n_points, limit


@dataclass(frozen=True)
class DecodedTrajectory:
    """A JointTrajectory's content.

    stamp_ns: header.stamp [ns]; frame_id; joint_names: list of str; times_ns: (M,) int64
    time_from_start of each point [ns]. When every point gives the same number of values
    per field (``uniform``): ``fields[name]`` is an (M, count) float64 array, or None when
    no point gives that field (count 0). Otherwise ``points`` holds one dict per point
    (field name -> (count,) array) and ``fields`` is empty.
    """

    stamp_ns: int
    frame_id: str
    joint_names: list
    times_ns: np.ndarray
    fields: dict
    points: list | None = None

    @property
    def uniform(self) -> bool:
        return self.points is None

    @property
    def n_points(self) -> int:
        return int(self.times_ns.shape[0])


class _Reader:
    """Sequential CDR reads from ``buf`` (uint8 array) starting at ``pos`` (payload offset)."""

    def __init__(self, buf: np.ndarray, endian: str):
        self.buf, self.endian = buf, endian
        self.base = 4  # the payload starts after the encapsulation header
        self.pos = 0
        self.u32 = np.dtype(endian + "u4")
        self.i32 = np.dtype(endian + "i4")
        self.f64 = np.dtype(endian + "f8")

    def align(self, size: int) -> None:
        self.pos += (-self.pos) % size

    def _need(self, n: int, what: str) -> None:
        if self.base + self.pos + n > self.buf.size:
            raise TrajectoryCdrError(f"truncated: {what} at byte {self.pos} needs {n} bytes, "
                                     f"{self.buf.size - self.base - self.pos} left")

    def scalar(self, dtype: np.dtype, what: str):
        self.align(dtype.itemsize)
        self._need(dtype.itemsize, what)
        value = np.frombuffer(self.buf, dtype, 1, self.base + self.pos)[0]
        self.pos += dtype.itemsize
        return int(value)

    def string(self, what: str) -> str:
        n = self.scalar(self.u32, what + " length")
        self._need(n, what)
        raw = self.buf[self.base + self.pos:self.base + self.pos + n].tobytes()
        self.pos += n
        if n == 0 or raw[-1] != 0:
            raise TrajectoryCdrError(f"{what}: not a NUL-terminated string")
        try:
            return raw[:-1].decode("utf-8")
        except UnicodeDecodeError as err:
            raise TrajectoryCdrError(f"{what}: not UTF-8 ({err})") from err

    def doubles(self, count: int, what: str) -> np.ndarray:
        if count == 0:
            return np.empty(0)
        self.align(8)
        self._need(8 * count, what)
        out = np.frombuffer(self.buf, self.f64, count, self.base + self.pos).astype(float)
        self.pos += 8 * count
        return out

    def point(self, index: int):
        """One JointTrajectoryPoint: ({field: values}, time [ns], {field: (count offset, values offset)})."""
        start = self.pos
        values, offsets = {}, {}
        for name in POINT_FIELDS:
            count = self.scalar(self.u32, f"point {index} {name} count")
            count_at = self.pos - 4
            if count > (self.buf.size - self.base - self.pos) // 8:
                raise TrajectoryCdrError(f"truncated: point {index} claims {count} {name}")
            values[name] = self.doubles(count, f"point {index} {name}")
            offsets[name] = (count_at - start, (self.pos - 8 * count) - start, count)
        sec = self.scalar(self.i32, f"point {index} time_from_start.sec")
        offsets["sec"] = self.pos - 4 - start
        nanosec = self.scalar(self.u32, f"point {index} time_from_start.nanosec")
        offsets["size"] = self.pos - start
        return values, sec * 1_000_000_000 + nanosec, offsets


def decode_joint_trajectory(data, max_points: int | None = None) -> DecodedTrajectory:
    """Read the CDR bytes ``data`` (bytes, memoryview or uint8 array) of a JointTrajectory.

    ``max_points``: refuse (TooManyPoints) a message with more points, before reading
    them. Raises TrajectoryCdrError on bytes that do not hold a JointTrajectory.
    """
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data.reshape(-1)
    if buf.size < 4:
        raise TrajectoryCdrError(f"truncated: {buf.size} bytes, no encapsulation header")
    endian = _ENCAPSULATIONS.get(buf[:2].tobytes())
    if endian is None:
        raise TrajectoryCdrError(f"unsupported CDR encapsulation {buf[:2].tobytes().hex()} (plain CDR expected)")
    r = _Reader(buf, endian)
    sec = r.scalar(r.i32, "header.stamp.sec")
    nanosec = r.scalar(r.u32, "header.stamp.nanosec")
    frame_id = r.string("header.frame_id")
    n_names = r.scalar(r.u32, "joint_names count")
    if n_names > buf.size // 4:
        raise TrajectoryCdrError(f"truncated: {n_names} joint names claimed")
    names = [r.string(f"joint_names[{k}]") for k in range(n_names)]
    m = r.scalar(r.u32, "points count")
    if max_points is not None and m > max_points:
        raise TooManyPoints(m, max_points)
    if m > (buf.size - 4 - r.pos) // 24:  # a point holds at least 4 counts and time_from_start
        raise TrajectoryCdrError(f"truncated: {m} points claimed in {buf.size} bytes")
    stamp_ns = sec * 1_000_000_000 + nanosec
    if m == 0:
        return DecodedTrajectory(stamp_ns, frame_id, names, np.empty(0, dtype=np.int64), {})

    first = r.pos
    templates = []
    for i in range(min(m, 2)):
        values, t_ns, offsets = r.point(i)
        templates.append((values, t_ns, offsets))
    layouts = _layouts(first, templates, m)
    if layouts is not None and _counts_match(r, layouts, m):
        return DecodedTrajectory(stamp_ns, frame_id, names, _times(r, layouts, m), _fields(r, layouts, m))
    # Points differ: read them one by one (the validation names the wrong one).
    r.pos = first
    points, times = [], np.empty(m, dtype=np.int64)
    for i in range(m):
        values, t_ns, _ = r.point(i)
        points.append(values)
        times[i] = t_ns
    return DecodedTrajectory(stamp_ns, frame_id, names, times, {}, points)


def _layouts(first: int, templates, m: int):
    """The groups of points sharing one layout, [(index of the first, step, payload offset of
    the first, stride [bytes], number of points, offsets)], or None when the first points'
    counts differ. A point's layout depends on its start offset modulo 8 (0 or 4, the
    padding before its doubles); the phase of the next point follows from the size."""
    o0 = templates[0][2]
    s0 = o0["size"]
    if m == 1:
        return [(0, 1, first, s0, 1, o0)]
    o1 = templates[1][2]
    if any(o0[f][2] != o1[f][2] for f in POINT_FIELDS):
        return None
    if (first + s0) % 8 == first % 8:
        return [(0, 1, first, s0, m, o0)]
    s1 = o1["size"]
    if s1 % 8 == 0:  # point 1 onwards keep point 1's phase
        return [(0, 1, first, s0, 1, o0), (1, 1, first + s0, s1, m - 1, o1)]
    return [(0, 2, first, s0 + s1, (m + 1) // 2, o0), (1, 2, first + s0, s0 + s1, m // 2, o1)]


def _strided(r: _Reader, start: int, stride: int, n: int, dtype: np.dtype, width: int = 1) -> np.ndarray:
    """(n, width) read-only view of ``dtype`` values at payload offset ``start`` + i * stride
    (bounds checked here: ``as_strided`` does not)."""
    begin = r.base + start
    end = begin + (n - 1) * stride + width * dtype.itemsize
    if end > r.buf.size:
        raise TrajectoryCdrError(f"truncated: {n} points need {end} bytes, the message has {r.buf.size}")
    first = np.frombuffer(r.buf, dtype, 1, begin)
    return np.lib.stride_tricks.as_strided(first, shape=(n, width), strides=(stride, dtype.itemsize),
                                           writeable=False)


def _counts_match(r: _Reader, layouts, m: int) -> bool:
    """Whether every point holds the counts of its group's layout (and the buffer all the points)."""
    for _, _, start, stride, n, offsets in layouts:
        if r.base + start + n * stride > r.buf.size:
            return False
        for name in POINT_FIELDS:
            count_at, _, count = offsets[name]
            if not np.all(_strided(r, start + count_at, stride, n, r.u32) == count):
                return False
    return True


def _times(r: _Reader, layouts, m: int) -> np.ndarray:
    out = np.empty(m, dtype=np.int64)
    for index, step, start, stride, n, offsets in layouts:
        sec = _strided(r, start + offsets["sec"], stride, n, r.i32)[:, 0].astype(np.int64)
        nanosec = _strided(r, start + offsets["sec"] + 4, stride, n, r.u32)[:, 0].astype(np.int64)
        out[index::step][:n] = sec * 1_000_000_000 + nanosec
    return out


def _fields(r: _Reader, layouts, m: int) -> dict:
    out = {}
    for name in POINT_FIELDS:
        count = layouts[0][5][name][2]
        if count == 0:
            out[name] = None
            continue
        arr = np.empty((m, count))
        for index, step, start, stride, n, offsets in layouts:
            view, dest = _strided(r, start + offsets[name][1], stride, n, r.f64, count), arr[index::step][:n]
            for lo in range(0, n, COPY_BLOCK):  # short numpy calls: see COPY_BLOCK
                dest[lo:lo + COPY_BLOCK] = view[lo:lo + COPY_BLOCK]
        out[name] = arr
    return out
