"""QoS profiles as rosbag2 Jazzy serialises them (``offered_qos_profiles``, metadata version 9).

rosbag2 writes a YAML sequence (yaml-cpp block style, no trailing newline) of maps with the keys
history, depth, reliability, durability, deadline{sec,nsec}, lifespan{sec,nsec}, liveliness,
liveliness_lease_duration{sec,nsec}, avoid_ros_namespace_conventions; policies as the rmw
strings (``keep_last``, ``reliable``, ``volatile``, ``automatic``, ``unknown`` ...), durations
split in seconds and nanoseconds (infinite = 9223372036 s 854775807 ns).
"""

from __future__ import annotations

from .yaml_emit import dump_yaml

_NS_PER_S = 1_000_000_000


def _policy_name(policy) -> str:
    """rmw's string for a policy enum member (its name in lower case, e.g. ``best_effort``)."""
    name = getattr(policy, "name", None)
    if name is None:
        raise ValueError(f"QoS policy: expected an rclpy policy enum, got {policy!r}")
    return name.lower()


def _duration(duration) -> dict:
    """``{'sec', 'nsec'}`` of an rclpy Duration (or a number of nanoseconds)."""
    ns = int(getattr(duration, "nanoseconds", duration))
    return {"sec": ns // _NS_PER_S, "nsec": ns % _NS_PER_S}


def qos_profile_dict(profile) -> dict:
    """One rclpy ``QoSProfile`` as rosbag2's ordered map."""
    return {
        "history": _policy_name(profile.history),
        "depth": int(profile.depth),
        "reliability": _policy_name(profile.reliability),
        "durability": _policy_name(profile.durability),
        "deadline": _duration(profile.deadline),
        "lifespan": _duration(profile.lifespan),
        "liveliness": _policy_name(profile.liveliness),
        "liveliness_lease_duration": _duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def offered_qos_yaml(profiles) -> str:
    """The ``offered_qos_profiles`` channel-metadata string for a list of rclpy QoS profiles."""
    return dump_yaml([qos_profile_dict(p) for p in profiles])
