"""What both control laws share: the law names, the output of one evaluation, the checks of
gains and limits, and the attribute type that keeps a law's arrays ready for its kernel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import backend
from ..checks import joint_vector

#: The control laws the controller can run (its ``law`` parameter).
LAWS = ("pd_gravity", "computed_torque")


def check_law(law) -> str:
    """``law`` if it is one of LAWS, else ValueError naming the choices."""
    if law not in LAWS:
        raise ValueError(f"law: must be one of {list(LAWS)}, got {law!r}")
    return law


def check_gains(values, name: str) -> np.ndarray:
    """6 finite gains >= 0, or ValueError naming ``name``."""
    arr = joint_vector(values, name)
    if np.any(arr < 0):
        raise ValueError(f"{name}: every gain must be >= 0, got {arr.tolist()}")
    return arr


def check_limits(values, name: str) -> np.ndarray:
    """6 finite limits > 0, or ValueError naming ``name``."""
    arr = joint_vector(values, name)
    if np.any(arr <= 0):
        raise ValueError(f"{name}: every limit must be > 0, got {arr.tolist()}")
    return arr


@dataclass
class LawOutput:
    """One evaluation: torque after saturation (6,) [N m] and the mask of saturated joints (6,) bool."""

    torque: np.ndarray
    saturated: np.ndarray


class _KernelArray:
    """A law attribute stored as ``backend.kernel_array(value)`` whenever it is set (at
    construction, or by the controller's parameter changes), so that the per-update kernel
    call passes it as it is; read back as ``obj.<name>`` or, on the hot path, ``obj._<name>``."""

    def __set_name__(self, owner, name):
        self.stored = "_" + name

    def __get__(self, obj, objtype=None):
        return self if obj is None else getattr(obj, self.stored)

    def __set__(self, obj, value):
        setattr(obj, self.stored, backend.kernel_array(value))
