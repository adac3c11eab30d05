"""The URDF read back as a joint tree (cea_arm_model.urdf_tree): its transforms against the MDH
forward kinematics, quaternions and roll-pitch-yaw against independent formulas, bad input."""

import math

import numpy as np
import pytest

from cea_arm_model import link_frames
from cea_arm_model.urdf import urdf_string
from cea_arm_model.urdf_tree import (
    UrdfTreeError, joint_transform, read_joints, rotation_to_quaternion, rpy_to_rotation,
)
from cea_arm_model.kinematics import axis_angle_to_rotation


def _chain(joints, q_by_name, root, tip):
    """The pose of ``tip`` in ``root`` by composing the joints from root to tip."""
    by_child = {j.child: j for j in joints}
    pose, link = np.eye(4), tip
    while link != root:
        joint = by_child[link]
        pose = joint_transform(joint, q_by_name.get(joint.name, 0.0)) @ pose
        link = joint.parent
    return pose


def test_the_urdf_tree_poses_every_link_as_the_mdh_model(params, rng):
    joints = read_joints(urdf_string(params))
    assert [j.name for j in joints if j.kind == "revolute"] == list(params.joint_names)
    for q in rng.uniform(params.q_min, params.q_max, size=(20, 6)):
        frames = link_frames(params, q)                 # R_1..R_6, R_E in frame 0 (= base_link)
        named = dict(zip(params.joint_names, q))
        for i in range(6):
            assert np.allclose(_chain(joints, named, "base_link", f"link{i + 1}"), frames[i], atol=1e-12)
        assert np.allclose(_chain(joints, named, "base_link", "tool0"), frames[6], atol=1e-12)
        assert np.allclose(_chain(joints, named, "base_link", "base"), np.eye(4), atol=1e-15)


def test_rpy_is_yaw_pitch_roll_about_fixed_axes(rng):
    x, y, z = np.eye(3)
    for roll, pitch, yaw in rng.uniform(-math.pi, math.pi, size=(20, 3)):
        expected = axis_angle_to_rotation(z, yaw) @ axis_angle_to_rotation(y, pitch) @ axis_angle_to_rotation(x, roll)
        assert np.allclose(rpy_to_rotation(roll, pitch, yaw), expected, atol=1e-14)


def _quaternion_matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.7, math.pi / 2, math.pi - 1e-9, math.pi])
def test_quaternion_of_a_rotation_rebuilds_it(rng, angle):
    for axis in [*np.eye(3), *rng.normal(size=(10, 3))]:
        rot = axis_angle_to_rotation(axis, angle)
        q = rotation_to_quaternion(rot)
        assert np.isclose(np.linalg.norm(q), 1.0) and q[3] >= 0.0
        assert np.allclose(_quaternion_matrix(q), rot, atol=1e-12)


@pytest.mark.parametrize("text, match", [
    ("<robot", "not XML"),
    ("<model/>", "not <robot>"),
    ('<robot><joint name="a" type="prismatic"><parent link="p"/><child link="c"/></joint></robot>', "prismatic"),
    ('<robot><joint name="a" type="fixed"><child link="c"/></joint></robot>', "<parent>"),
    ('<robot><joint name="a" type="fixed"><parent link="p"/><child link="c"/>'
     '<origin xyz="0 nan 0"/></joint></robot>', "finite"),
    ('<robot><joint name="a" type="revolute"><parent link="p"/><child link="c"/>'
     '<axis xyz="0 0 0"/></joint></robot>', "zero axis"),
])
def test_bad_urdf_is_refused_naming_the_element(text, match):
    with pytest.raises(UrdfTreeError, match=match):
        read_joints(text)
