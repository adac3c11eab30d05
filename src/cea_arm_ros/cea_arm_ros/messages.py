"""Message helpers every node shares: times as integer nanoseconds, JointState <-> arrays.

Imports message packages only (no rclpy), so the offline bag library and pure modules may
use it; ``cea_arm_model`` is imported on the first JointState use, so that the recorder and
replay, which only need the time helpers, do not load the model (scipy: ~1.5 s, 60 MB).

Times: a builtin_interfaces ``Time`` or ``Duration`` is ``sec`` (int32) + ``nanosec`` in
[0, 1e9). ``to_ns`` gives the exact integer; ``time_from_ns`` / ``duration_from_ns`` go
back, refusing what the fields cannot hold. Where float seconds are needed they come from
the integer with one rounding: ``ns / 1e9`` correctly rounded (``ns_to_seconds``), and
seconds become nanoseconds by rounding to the nearest (``seconds_to_ns``).

Joint states: ``JointStateDecoder`` reads a message's fields into arrays in the arm's joint
order with ``cea_arm_model.joints`` (its ``JointOrderError`` vocabulary);
``joint_state_message`` builds one from arrays.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration, Time
from sensor_msgs.msg import JointState

NS_PER_S = 1_000_000_000
_SEC_MIN, _SEC_MAX = -(2**31), 2**31 - 1  # builtin_interfaces sec is int32


def to_ns(stamp) -> int:
    """A ``Time`` or ``Duration`` (anything with ``sec``, ``nanosec``) as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _split(ns: int, what: str, minimum: int) -> tuple[int, int]:
    if isinstance(ns, bool) or not isinstance(ns, (int, np.integer)):
        raise TypeError(f"{what}: expected an integer number of nanoseconds, got {type(ns).__name__}")
    sec, nanosec = divmod(int(ns), NS_PER_S)
    if not minimum <= sec <= _SEC_MAX:
        raise ValueError(f"{what}: {int(ns)} ns is outside what its int32 seconds hold "
                         f"([{minimum}, {_SEC_MAX}] s)")
    return sec, nanosec


def time_from_ns(ns: int) -> Time:
    """A ``Time`` of ``ns`` >= 0 nanoseconds (ROS time is never negative); ValueError otherwise."""
    sec, nanosec = _split(ns, "time", 0)
    return Time(sec=sec, nanosec=nanosec)


def duration_from_ns(ns: int) -> Duration:
    """A ``Duration`` of ``ns`` nanoseconds (negative allowed: sec < 0, nanosec in [0, 1e9))."""
    sec, nanosec = _split(ns, "duration", _SEC_MIN)
    return Duration(sec=sec, nanosec=nanosec)


def ns_to_seconds(ns: int) -> float:
    """Integer nanoseconds as seconds [s], correctly rounded (``ns / 1e9``)."""
    return int(ns) / NS_PER_S


def seconds_to_ns(seconds: float) -> int:
    """Seconds [s] as the nearest integer nanoseconds (ties to even); ValueError if not finite."""
    seconds = float(seconds)
    if not math.isfinite(seconds):
        raise ValueError(f"seconds: expected a finite time, got {seconds}")
    return round(seconds * NS_PER_S)


def to_seconds(stamp) -> float:
    """A ``Time`` or ``Duration`` as seconds [s]: ``ns_to_seconds(to_ns(stamp))``."""
    return ns_to_seconds(to_ns(stamp))


def duration_from_seconds(seconds: float) -> Duration:
    """A ``Duration`` of ``seconds`` [s], rounded to the nearest nanosecond."""
    return duration_from_ns(seconds_to_ns(seconds))


def serialized_stamp_ns(data) -> int | None:
    """``header.stamp`` [ns] of a serialized (CDR) message whose first field is a std_msgs/Header
    (JointState, JointTrajectory, ...), read from its first 12 bytes without deserialising it;
    None when ``data`` is too short or not plain CDR (then deserialise it to find out why)."""
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    order = "little" if data[1] == 1 else "big"
    sec = int.from_bytes(data[4:8], order, signed=True)
    return sec * NS_PER_S + int.from_bytes(data[8:12], order)


def _joints():
    """The module ``cea_arm_model.joints`` (imported on first use, see the module docstring)."""
    from cea_arm_model import joints

    return joints


class JointStateDecoder:
    """Reads ``sensor_msgs/JointState`` fields into arrays in the arm's joint order.

    joint_names: the arm's order (default ``cea_arm_model.JOINT_NAMES``). The permutation of
    the last name list seen is kept, so a stream that always lists its names the same way
    costs one check. Refusals raise ``cea_arm_model.joints.JointOrderError``.
    """

    def __init__(self, joint_names=None):
        self._joints = _joints()
        self.joint_names = tuple(self._joints.JOINT_NAMES if joint_names is None else joint_names)
        self._names = None  # list: the last names seen
        self._order = None

    def order(self, names) -> np.ndarray | None:
        """``joint_order(names, joint_names)``, from the cache when ``names`` did not change."""
        if names != self._names:
            order = self._joints.joint_order(names, self.joint_names)  # raises before the cache changes
            self._names, self._order = list(names), order
        return self._order

    def arrays(self, msg, fields=("position", "velocity"), *, empty_as_nan: bool = False) -> np.ndarray:
        """Float array (len(fields), 6) of ``msg``'s ``fields`` in the arm's order.

        Every field must hold one value per name (``wrong lengths`` otherwise); with
        ``empty_as_nan`` an empty field gives a row of NaN (e.g. the position of an
        effort command). Values are not checked for finiteness.
        """
        order = self.order(msg.name)
        n = len(self._names)
        rows = [getattr(msg, field) for field in fields]
        for k, values in enumerate(rows):
            if len(values) != n:
                if len(values) == 0 and empty_as_nan:
                    rows[k] = np.full(n, np.nan)
                else:
                    raise self._joints.JointOrderError(
                        "wrong lengths", f"wrong lengths: {n} names but {len(values)} {fields[k]} values")
        arr = np.array(rows, dtype=float)
        return arr if order is None else arr[:, order]


def joint_state_message(stamp_ns: int = 0, position=(), velocity=(), effort=(), joint_names=None) -> JointState:
    """A ``JointState`` stamped ``stamp_ns`` [ns] with arrays (6,) (or empty) in ``joint_names`` order
    (default ``cea_arm_model.JOINT_NAMES``)."""
    msg = JointState(name=list(_joints().JOINT_NAMES if joint_names is None else joint_names))
    msg.header.stamp = time_from_ns(stamp_ns)
    n = len(msg.name)
    for field, values in (("position", position), ("velocity", velocity), ("effort", effort)):
        values = [float(v) for v in np.asarray(values, dtype=float).reshape(-1)]
        if values and len(values) != n:
            raise _joints().JointOrderError("wrong lengths",
                                            f"wrong lengths: {n} names but {len(values)} {field} values")
        setattr(msg, field, values)
    return msg
