"""A URDF's kinematic tree read back, and the transforms of its joints for a configuration.

What robot_state_publisher computes: for every joint, the pose of its child link in its
parent link, ``T = T_origin Rot(axis, q)`` for a revolute or continuous joint (``q`` of the
joint's name) and ``T_origin`` for a fixed one. URDF origins are ``xyz`` [m] and ``rpy``
[rad] (fixed-axis roll, pitch, yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``). Pure: no ROS import.
Quaternions are (x, y, z, w), the order of geometry_msgs/Quaternion.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from .kinematics import axis_angle_to_rotation

MOVING_TYPES = ("revolute", "continuous")


class UrdfTreeError(ValueError):
    """The URDF text is no kinematic tree this reader handles (the element is named)."""


@dataclass(frozen=True)
class UrdfJoint:
    """One joint: ``origin`` (4, 4) is the child link's frame in the parent's at q = 0;
    ``axis`` (3,) a unit vector in the child's frame (revolute and continuous joints)."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray


def rpy_to_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw as a rotation matrix (3, 3)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rotation_to_quaternion(rot) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (3, 3), w >= 0 (Shepperd's method)."""
    m = np.asarray(rot, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > max(m[0, 0], m[1, 1], m[2, 2]):
        w = 0.5 * math.sqrt(1.0 + trace)
        q = np.array([(m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w), (m[1, 0] - m[0, 1]) / (4 * w), w])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 0.0))
        q = np.zeros(4)
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
        q[3] = (m[k, j] - m[j, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def _floats(text: str | None, n: int, what: str) -> list[float]:
    values = (text or " ".join(["0"] * n)).split()
    try:
        numbers = [float(v) for v in values]
    except ValueError:
        numbers = []
    if len(numbers) != n or not all(math.isfinite(v) for v in numbers):
        raise UrdfTreeError(f"{what}: expected {n} finite numbers, got {text!r}")
    return numbers


def read_joints(urdf_text: str) -> list[UrdfJoint]:
    """Every ``<joint>`` of a URDF, in document order."""
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as err:
        raise UrdfTreeError(f"not XML: {err}") from err
    if root.tag != "robot":
        raise UrdfTreeError(f"root element is <{root.tag}>, not <robot>")
    joints = []
    for element in root.findall("joint"):
        name, kind = element.get("name"), element.get("type")
        parent, child = element.find("parent"), element.find("child")
        if not name or kind is None or parent is None or child is None:
            raise UrdfTreeError(f"joint {name!r}: needs a name, a type, <parent> and <child>")
        if kind not in (*MOVING_TYPES, "fixed"):
            raise UrdfTreeError(f"joint {name}: type {kind!r} is not revolute, continuous or fixed")
        origin = element.find("origin")
        xyz = _floats(None if origin is None else origin.get("xyz"), 3, f"joint {name} origin xyz")
        rpy = _floats(None if origin is None else origin.get("rpy"), 3, f"joint {name} origin rpy")
        axis_element = element.find("axis")
        axis = np.array(_floats(axis_element.get("xyz") if axis_element is not None else "1 0 0", 3,
                                f"joint {name} axis"))
        if kind in MOVING_TYPES:
            norm = np.linalg.norm(axis)
            if norm == 0.0:
                raise UrdfTreeError(f"joint {name}: zero axis")
            axis = axis / norm
        transform = np.eye(4)
        transform[:3, :3] = rpy_to_rotation(*rpy)
        transform[:3, 3] = xyz
        joints.append(UrdfJoint(name, kind, parent.get("link"), child.get("link"), transform, axis))
    return joints


def joint_transform(joint: UrdfJoint, q: float = 0.0) -> np.ndarray:
    """The child link's frame in the parent's (4, 4) at joint position ``q`` [rad]."""
    if joint.kind not in MOVING_TYPES:
        return joint.origin.copy()
    motion = np.eye(4)
    motion[:3, :3] = axis_angle_to_rotation(joint.axis, q)
    return joint.origin @ motion
