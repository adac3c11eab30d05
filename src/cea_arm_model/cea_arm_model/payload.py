"""A payload on the arm: a point mass at the tool, added to body 6 (``with_payload``).

Its own module because it needs both the parameters and the kinematics (the tool frame's
placement), and ``kinematics`` imports ``params``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .kinematics import mdh_transform
from .params import ArmParams, _frozen


def with_payload(params: ArmParams, mass: float, position=(0.0, 0.0, 0.0)) -> ArmParams:
    """The arm carrying a point mass ``mass`` [kg] at ``position`` (3,) [m] in the tool frame E.

    The point mass becomes part of body 6 (E is fixed to it): body 6's mass becomes
    m6 + mass, its centre of mass the mass-weighted mean of G_6 and the point, and its tensor
    about O_6 gains ``mass (|p|^2 I3 - p p^T)`` (parallel axes; p the point in R_6), from which
    ``ArmParams`` derives the tensor about the new G_6 by Huygens. ``mass`` 0 returns
    ``params`` itself. Raises ValueError for a negative or non-finite mass or a position that
    is not 3 finite values.
    """
    try:
        m = float(mass)
    except (TypeError, ValueError) as err:
        raise ValueError(f"payload mass: expected a number of kg, got {mass!r}") from err
    if not (math.isfinite(m) and m >= 0.0):
        raise ValueError(f"payload mass: must be a finite mass >= 0 kg, got {mass!r}")
    try:
        p_tool = np.asarray(position, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"payload position: expected 3 numbers [m], got {position!r}") from err
    if p_tool.shape != (3,):
        raise ValueError(f"payload position: expected 3 values (x, y, z) [m] in the tool frame, got shape {p_tool.shape}")
    if not np.all(np.isfinite(p_tool)):
        raise ValueError(f"payload position: holds NaN or infinite values: {p_tool.tolist()}")
    if m == 0.0:
        return params
    g_6e = mdh_transform(params.alpha[6], params.d[6], params.theta_offset[6], params.r[6])
    p = g_6e[:3, :3] @ p_tool + g_6e[:3, 3]  # the point in R_6 [m]
    mass_all = np.array(params.mass)
    com = np.array(params.com)
    inertia = np.array(params.inertia_origin)
    m6 = mass_all[5]
    com[5] = (m6 * com[5] + m * p) / (m6 + m)
    mass_all[5] = m6 + m
    inertia[5] += m * (p @ p * np.eye(3) - np.outer(p, p))
    return dataclasses.replace(params, mass=_frozen(mass_all), com=_frozen(com), inertia_origin=_frozen(inertia),
                               source=f"{params.source} + payload {m:g} kg at {p_tool.tolist()} m (tool frame)")
