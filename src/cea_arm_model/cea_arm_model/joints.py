"""The arm's joint order, and values received by name put into it (no ROS here).

The arm has ``N_JOINTS`` = 6 revolute joints named ``JOINT_NAMES`` = ``joint1`` .. ``joint6``
(the packaged parameter file's ``joint_names``, the ROS interface's names). Every array
over joints in this project, shape (6,) or (..., 6), is in that order.

A message lists its joints by name, in any order. ``joint_order`` checks such a list and
gives the permutation into the arm's order; ``reorder`` applies it to values. Both refuse
with a ``JointOrderError`` whose ``kind`` is one of ``JOINT_ORDER_FAULTS``:

* ``"wrong lengths"``: the values are not one per name;
* ``"unknown joint names"``: a name that is no joint of the arm;
* ``"repeated joint names"``: a name listed twice (its value would be ambiguous);
* ``"missing joints"``: an arm joint without a value.
"""

from __future__ import annotations

import numpy as np

JOINT_NAMES = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
N_JOINTS = len(JOINT_NAMES)
JOINT_ORDER_FAULTS = ("wrong lengths", "unknown joint names", "repeated joint names", "missing joints")


class JointOrderError(ValueError):
    """Names (or values given by name) that cannot be put into the arm's joint order.

    ``kind``: one of ``JOINT_ORDER_FAULTS`` (for per-kind counting or log throttling);
    ``str()`` starts with the kind and names the joints at fault.
    """

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def joint_order(names, joint_names=JOINT_NAMES) -> np.ndarray | None:
    """Indices ``idx`` (n,) such that ``values[..., idx]`` is in ``joint_names`` order.

    names: the received names, one per value; joint_names: the arm's order (default
    ``JOINT_NAMES``). Returns None when ``names`` already is the arm's order (no copy
    needed). Raises ``JointOrderError`` for unknown, repeated or missing names.
    """
    names = [str(n) for n in names]
    arm = [str(n) for n in joint_names]
    if names == arm:
        return None
    unknown = [n for n in names if n not in arm]
    if unknown:
        raise JointOrderError("unknown joint names", f"unknown joint names {unknown}: the arm's joints are {arm}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise JointOrderError("repeated joint names", f"repeated joint names {repeated}: each joint must appear once")
    missing = [n for n in arm if n not in names]
    if missing:
        raise JointOrderError("missing joints", f"missing joints {missing}: the arm's joints are {arm}")
    return np.array([names.index(n) for n in arm], dtype=np.intp)


def reorder(names, values, joint_names=JOINT_NAMES, what: str = "values") -> np.ndarray:
    """``values`` (..., len(names)) given in ``names`` order, as a float array (..., 6) in
    ``joint_names`` order (a new array).

    what: the plural noun the length error uses for the values (e.g. ``"efforts"``).
    Raises ``JointOrderError``: ``"wrong lengths"`` when the last axis of ``values`` does
    not hold one value per name, else as ``joint_order``. Values are not checked for
    finiteness.
    """
    names = list(names)
    arr = np.array(values, dtype=float)
    n_values = arr.shape[-1] if arr.ndim else 0
    if n_values != len(names):
        raise JointOrderError("wrong lengths", f"wrong lengths: {len(names)} names but {n_values} {what}")
    order = joint_order(names, joint_names)
    return arr if order is None else arr[..., order]
