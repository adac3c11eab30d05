"""The arm's joint order and the one reorder function (cea_arm_model.joints)."""

import numpy as np
import pytest

from cea_arm_model import JOINT_NAMES, N_JOINTS, JointOrderError, joint_order, load_params, reorder
from cea_arm_model.joints import JOINT_ORDER_FAULTS

NAMES = list(JOINT_NAMES)


def test_names_are_the_parameter_files_and_the_interfaces():
    assert NAMES == [f"joint{i}" for i in range(1, 7)]
    assert N_JOINTS == 6
    assert tuple(load_params().joint_names) == JOINT_NAMES


def test_arm_order_needs_no_permutation():
    assert joint_order(NAMES) is None
    values = np.arange(6.0)
    out = reorder(NAMES, values)
    np.testing.assert_array_equal(out, values)
    out[0] = 99.0
    assert values[0] == 0.0, "reorder must return a new array"


def test_any_permutation_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(20):
        values = rng.normal(size=6)
        perm = rng.permutation(6)
        names = [NAMES[j] for j in perm]
        np.testing.assert_array_equal(reorder(names, values[perm]), values)
        order = joint_order(names)
        # order maps received -> arm; its inverse maps back to the received order
        np.testing.assert_array_equal(values[perm][order], values)
        np.testing.assert_array_equal(reorder(names, values[perm])[np.argsort(order)], values[perm])


def test_leading_axes_are_kept():
    rng = np.random.default_rng(1)
    values = rng.normal(size=(4, 3, 6))
    perm = rng.permutation(6)
    out = reorder([NAMES[j] for j in perm], values[..., perm])
    assert out.shape == (4, 3, 6)
    np.testing.assert_array_equal(out, values)


def test_other_arm_names():
    arm = ("a", "b", "c")
    np.testing.assert_array_equal(reorder(["c", "a", "b"], [3.0, 1.0, 2.0], arm), [1.0, 2.0, 3.0])


@pytest.mark.parametrize("names, values, kind, match", [
    (NAMES[:5] + ["elbow"], [0.0] * 6, "unknown joint names", r"^unknown joint names \['elbow'\]: the arm's joints are"),
    (NAMES[:5], [0.0] * 5, "missing joints", r"^missing joints \['joint6'\]"),
    ([], [], "missing joints", r"^missing joints \['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint6'\]"),
    (NAMES + ["joint1"], [0.0] * 7, "repeated joint names", r"^repeated joint names \['joint1'\]"),
    # a repeat that also hides a joint (joint6 given as a second joint2) is refused as the repeat
    (NAMES[:5] + ["joint2"], [0.0] * 6, "repeated joint names", r"^repeated joint names \['joint2'\]"),
    (NAMES, [0.0] * 5, "wrong lengths", r"^wrong lengths: 6 names but 5 values$"),
    (NAMES, np.zeros((2, 7)), "wrong lengths", r"^wrong lengths: 6 names but 7 values$"),
])
def test_every_fault_has_its_kind_and_names_the_joints(names, values, kind, match):
    with pytest.raises(JointOrderError, match=match) as info:
        reorder(names, values)
    assert info.value.kind == kind
    assert kind in JOINT_ORDER_FAULTS
    assert isinstance(info.value, ValueError)


def test_joint_order_refuses_like_reorder():
    for names in (NAMES[:5] + ["elbow"], NAMES[:5], NAMES[:5] + ["joint1"]):
        with pytest.raises(JointOrderError) as by_order:
            joint_order(names)
        with pytest.raises(JointOrderError) as by_reorder:
            reorder(names, np.zeros(len(names)))
        assert str(by_order.value) == str(by_reorder.value)


def test_what_names_the_values():
    with pytest.raises(JointOrderError, match="6 names but 4 efforts"):
        reorder(NAMES, np.zeros(4), what="efforts")


def test_joint_vector_is_the_one_check_of_a_joint_vector():
    from cea_arm_model.checks import joint_vector

    np.testing.assert_array_equal(joint_vector([1, 2, 3, 4, 5, 6], "kp"), np.arange(1.0, 7.0))
    with pytest.raises(ValueError, match=r"^kp: expected shape \(6,\), got \(5,\) \(5 values for 6 joints\)$"):
        joint_vector([1.0] * 5, "kp")
    with pytest.raises(ValueError, match=r"^kp: expected shape \(6,\), got \(2, 6\)$"):
        joint_vector(np.zeros((2, 6)), "kp")
    with pytest.raises(ValueError, match=r"^kp: holds NaN or infinite values \(first at index \(3,\)\)$"):
        joint_vector([0, 0, 0, np.inf, 0, 0], "kp")
    with pytest.raises(ValueError, match=r"^kp: expected numbers, got list"):
        joint_vector(["a"] * 6, "kp")
