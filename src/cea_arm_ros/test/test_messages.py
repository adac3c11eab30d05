"""Message helpers (cea_arm_ros.messages): integer-nanosecond times and JointState <-> arrays."""

from __future__ import annotations

import array

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from sensor_msgs.msg import JointState

from cea_arm_model import JOINT_NAMES, JointOrderError
from cea_arm_ros.messages import (
    NS_PER_S,
    JointStateDecoder,
    duration_from_ns,
    duration_from_seconds,
    joint_state_message,
    ns_to_seconds,
    seconds_to_ns,
    time_from_ns,
    to_ns,
    to_seconds,
)

NAMES = list(JOINT_NAMES)
INT32_MAX = 2**31 - 1


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 1_500_000_001, INT32_MAX * NS_PER_S + 999_999_999])
def test_time_round_trip(ns):
    t = time_from_ns(ns)
    assert isinstance(t, Time) and 0 <= t.nanosec < NS_PER_S
    assert to_ns(t) == ns
    assert t.sec * NS_PER_S + t.nanosec == ns  # the fields themselves (identity)


@pytest.mark.parametrize("ns", [0, 1, -1, -1_500_000_000, 2_250_000_000, -(2**31) * NS_PER_S])
def test_duration_round_trip_negative_included(ns):
    d = duration_from_ns(ns)
    assert isinstance(d, Duration) and 0 <= d.nanosec < NS_PER_S
    assert to_ns(d) == ns


def test_negative_duration_fields_follow_builtin_interfaces():
    d = duration_from_ns(-1)  # -1 ns = -1 s + 999999999 ns
    assert (d.sec, d.nanosec) == (-1, 999_999_999)


@pytest.mark.parametrize("ns, match", [
    (-1, r"time: -1 ns is outside"),
    ((INT32_MAX + 1) * NS_PER_S, r"time: .* outside what its int32 seconds hold"),
])
def test_time_refuses_negative_and_overflow(ns, match):
    with pytest.raises(ValueError, match=match):
        time_from_ns(ns)


def test_duration_refuses_overflow_and_non_integers():
    with pytest.raises(ValueError, match="duration: .* outside"):
        duration_from_ns((INT32_MAX + 1) * NS_PER_S)
    with pytest.raises(ValueError, match="duration: .* outside"):
        duration_from_ns(-(2**31 + 1) * NS_PER_S)
    with pytest.raises(TypeError, match="integer number of nanoseconds"):
        duration_from_ns(1.5)
    with pytest.raises(TypeError, match="integer number of nanoseconds"):
        time_from_ns(True)


def test_numpy_integers_are_accepted():
    assert to_ns(time_from_ns(np.int64(1_234_567_890_123))) == 1_234_567_890_123


def test_seconds_come_from_the_integer_with_one_rounding():
    for ns in (1, 3, 500_000_000, 1_234_567_890_123, 2**62 + 1):
        assert ns_to_seconds(ns) == ns / 1e9  # correctly rounded division
    assert to_seconds(Duration(sec=1, nanosec=500_000_000)) == 1.5
    assert to_seconds(Time(sec=2, nanosec=1)) == 2_000_000_001 / 1e9
    # the same stamp gives the same float whether it is a Time or a Duration
    assert to_seconds(Time(sec=7, nanosec=123)) == to_seconds(Duration(sec=7, nanosec=123))


def test_seconds_to_ns_rounds_to_nearest():
    assert seconds_to_ns(0.5) == 500_000_000
    assert seconds_to_ns(1e-10) == 0
    assert seconds_to_ns(0.9999999999) == 1_000_000_000
    assert seconds_to_ns(-0.25) == -250_000_000
    for ns in (0, 1, 123_456_789, 10 * NS_PER_S + 7):  # exact below 2**53 ns
        assert seconds_to_ns(ns_to_seconds(ns)) == ns
    with pytest.raises(ValueError, match="finite"):
        seconds_to_ns(float("nan"))
    d = duration_from_seconds(0.9999999999)
    assert (d.sec, d.nanosec) == (1, 0)


def _state(names, position, velocity=(), effort=(), stamp=Time(sec=3, nanosec=4)):
    msg = JointState(name=list(names))
    msg.header.stamp = stamp
    msg.position = array.array("d", position)
    msg.velocity = array.array("d", velocity)
    msg.effort = array.array("d", effort)
    return msg


def test_message_from_arrays_and_back_in_any_order():
    rng = np.random.default_rng(0)
    q, qd, tau = rng.normal(size=(3, 6))
    msg = joint_state_message(1_500_000_002, q, qd, tau)
    assert list(msg.name) == NAMES and to_ns(msg.header.stamp) == 1_500_000_002
    decoder = JointStateDecoder()
    np.testing.assert_array_equal(decoder.arrays(msg, ("position", "velocity", "effort")), [q, qd, tau])
    perm = rng.permutation(6)
    shuffled = _state([NAMES[j] for j in perm], q[perm], qd[perm], tau[perm])
    np.testing.assert_array_equal(decoder.arrays(shuffled, ("effort", "position")), [tau, q])


def test_empty_fields():
    msg = joint_state_message(0, effort=np.arange(6.0))
    assert len(msg.position) == 0 and len(msg.velocity) == 0
    decoder = JointStateDecoder()
    out = decoder.arrays(msg, ("position", "effort"), empty_as_nan=True)
    assert np.isnan(out[0]).all()
    np.testing.assert_array_equal(out[1], np.arange(6.0))
    with pytest.raises(JointOrderError, match=r"wrong lengths: 6 names but 0 position values") as info:
        decoder.arrays(msg, ("position",))
    assert info.value.kind == "wrong lengths"


@pytest.mark.parametrize("names, position, kind, match", [
    (NAMES[:5] + ["elbow"], [0.0] * 6, "unknown joint names", r"unknown joint names \['elbow'\]"),
    (NAMES[:5], [0.0] * 5, "missing joints", r"missing joints \['joint6'\]"),
    (NAMES + ["joint3"], [0.0] * 7, "repeated joint names", r"repeated joint names \['joint3'\]"),
    (NAMES, [0.0] * 5, "wrong lengths", r"wrong lengths: 6 names but 5 position values"),
])
def test_decoder_refuses_with_the_joint_order_vocabulary(names, position, kind, match):
    decoder = JointStateDecoder()
    decoder.arrays(_state(NAMES, [0.0] * 6), ("position",))  # a good one first: the cache must not hide the fault
    with pytest.raises(JointOrderError, match=match) as info:
        decoder.arrays(_state(names, position), ("position",))
    assert info.value.kind == kind


def test_decoder_cache_follows_the_names():
    decoder = JointStateDecoder()
    q = np.arange(6.0)
    rev = NAMES[::-1]
    for names, values in ((NAMES, q), (rev, q[::-1]), (NAMES, q), (rev, q[::-1])):
        np.testing.assert_array_equal(decoder.arrays(_state(names, values), ("position",))[0], q)


def test_message_refuses_a_wrong_count():
    with pytest.raises(JointOrderError, match="wrong lengths: 6 names but 5 velocity values"):
        joint_state_message(0, velocity=np.zeros(5))
