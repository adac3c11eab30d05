"""A sampled plan as the plain arrays a trajectory_msgs/JointTrajectory holds (no ROS import).

``time_from_start`` is a builtin_interfaces/Duration: integer seconds plus nanoseconds in
[0, 1e9). Times are rounded to whole nanoseconds once, here, and must stay strictly
increasing after rounding (ros2_control's joint_trajectory_controller refuses otherwise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NANOSECONDS_PER_SECOND = 1_000_000_000


@dataclass(frozen=True)
class TrajectoryArrays:
    """What goes into the message's points, one row per point.

    sec (M,) int, nanosec (M,) int: time_from_start; positions, velocities,
    accelerations (M, 6) [rad, rad/s, rad/s^2] as Python-float-ready float64 arrays.
    """

    sec: np.ndarray
    nanosec: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray

    def __len__(self) -> int:
        return int(self.sec.shape[0])


def split_seconds(t) -> tuple[np.ndarray, np.ndarray]:
    """Times t (M,) [s] >= 0 as (sec, nanosec) integer arrays, nanosec in [0, 1e9)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(t < 0.0):
        raise ValueError("t: expected a 1-D array of finite times >= 0 [s]")
    total_ns = np.rint(t * NANOSECONDS_PER_SECOND).astype(np.int64)
    return total_ns // NANOSECONDS_PER_SECOND, total_ns % NANOSECONDS_PER_SECOND


def join_seconds(sec, nanosec) -> np.ndarray:
    """Inverse of ``split_seconds``: (sec, nanosec) -> t [s] (M,), from the integer nanoseconds
    with one rounding (the rule of ``cea_arm_ros.messages.ns_to_seconds``)."""
    total_ns = np.asarray(sec, dtype=np.int64) * NANOSECONDS_PER_SECOND + np.asarray(nanosec, dtype=np.int64)
    return total_ns / NANOSECONDS_PER_SECOND


def trajectory_arrays(t, q, qdot, qddot) -> TrajectoryArrays:
    """Check a sampled plan (t (M,), q/qdot/qddot (M, 6)) and convert its times.

    Raises ValueError on mismatched shapes, non-finite values, or times that do not
    strictly increase once rounded to nanoseconds.
    """
    sec, nanosec = split_seconds(t)
    m = sec.shape[0]
    if m == 0:
        raise ValueError("plan: has no samples")
    arrays = []
    for name, values in (("q", q), ("qdot", qdot), ("qddot", qddot)):
        arr = np.ascontiguousarray(values, dtype=np.float64)
        if arr.shape != (m, 6):
            raise ValueError(f"{name}: expected shape ({m}, 6), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: holds NaN or infinite values")
        arrays.append(arr)
    total_ns = sec * NANOSECONDS_PER_SECOND + nanosec
    if np.any(np.diff(total_ns) <= 0):
        k = int(np.argmax(np.diff(total_ns) <= 0))
        raise ValueError(f"t: not strictly increasing at sample {k + 1} after rounding to nanoseconds")
    return TrajectoryArrays(sec, nanosec, *arrays)
