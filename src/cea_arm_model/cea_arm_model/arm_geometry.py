"""The arm as points and colours for drawing: link path, joint axes, tool, limit colours.

Pure numpy (no ROS, no plotting), so the live 3D view (``cea_arm_bringup.arm_markers``,
MarkerArray) and the bag's animation (``cea_arm_bag.animate``, matplotlib) draw the same
arm from the same numbers. Positions [m] in frame 0 (the URDF's ``base``); functions
marked [batch] accept ``q`` of shape (6,) or (N, 6) and keep the leading axis.

The link path follows the MDH construction, as the URDF's cylinders do: from O_(i-1) it
goes d_i along x_(i-1) to the corner P_i = O_i - r_i z_i, then r_i along z_i to O_i.
So ``path`` has 15 points, O_0, P_1, O_1, ..., P_6, O_6, P_E, O_E, and the frame
origin O_k is ``path[2 k]`` (k = 0..7, 7 = the tool point O_E).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import joint_array
from .kinematics import N_FRAMES, link_frames, tool_position
from .params import ArmParams

#: Frame origins O_0, O_1..O_6, O_E.
N_ORIGINS = N_FRAMES + 1
#: Points of the link path (the origins and the MDH corners between them).
N_PATH = 2 * N_FRAMES + 1
#: Alpha of the oldest point of a fading trail (the newest has 1).
TRAIL_ALPHA_MIN = 0.05
#: RGBA of what is drawn besides the joints: links, tool (and its trail), plan, goal.
LINK_RGBA = (0.55, 0.57, 0.62, 1.0)
TOOL_RGBA = (0.15, 0.45, 1.0, 1.0)
PLAN_RGBA = (1.0, 0.6, 0.0, 0.9)
GOAL_RGBA = (1.0, 0.2, 0.9, 0.6)


@dataclass(frozen=True)
class ArmPose:
    """The arm at one configuration (or a batch: every field gets the leading axis N).

    origins (8, 3): O_0 (the base, zero), O_1..O_6, O_E [m];
    path (15, 3): the link path (module docstring), ``path[2 k] == origins[k]``;
    axes (6, 3): unit joint axes z_1..z_6;
    tool (3,): O_E [m];
    margin (6,): distance of each joint to its nearer limit over half its range, in [0, 1];
    colours (6, 4): RGBA of each joint by its margin (``limit_colour``).
    """

    origins: np.ndarray
    path: np.ndarray
    axes: np.ndarray
    tool: np.ndarray
    margin: np.ndarray
    colours: np.ndarray


def reach(params: ArmParams) -> float:
    """Sum of the MDH lengths |d_i| + |r_i| [m]: the arm's size, to scale what is drawn."""
    return float(np.sum(np.abs(params.d)) + np.sum(np.abs(params.r)))


def limit_margin(params: ArmParams, q) -> np.ndarray:
    """Per joint, min(q - q_min, q_max - q) / ((q_max - q_min) / 2), clipped to [0, 1], (6,) [batch].

    1 at mid-range, 0 at (or past) a limit.
    """
    qa, batched = joint_array(q)
    half = (params.q_max - params.q_min) / 2.0
    m = np.clip(np.minimum(qa - params.q_min, params.q_max - qa) / half, 0.0, 1.0)
    return m if batched else m[0]


def limit_colour(margin) -> np.ndarray:
    """RGBA (..., 4) for margins (...) in [0, 1]: green (0, 1, 0) far from the limits,
    yellow at half, red (1, 0, 0) at a limit; red never increases and green never
    decreases with the margin. Raises ValueError for NaN or values outside [0, 1]."""
    m = np.asarray(margin, dtype=float)
    if not np.all(np.isfinite(m)) or np.any((m < 0.0) | (m > 1.0)):
        raise ValueError(f"margin: expected values in [0, 1], got {m.tolist()}")
    rgba = np.zeros(m.shape + (4,))
    rgba[..., 0] = np.minimum(1.0, 2.0 * (1.0 - m))
    rgba[..., 1] = np.minimum(1.0, 2.0 * m)
    rgba[..., 3] = 1.0
    return rgba


def arm_pose(params: ArmParams, q) -> ArmPose:
    """Everything drawn of the arm at ``q`` [rad] (``ArmPose``) [batch]."""
    qa, batched = joint_array(q)
    frames = link_frames(params, qa)                       # (N, 7, 4, 4): R_1..R_6, R_E
    n = qa.shape[0]
    origins = np.zeros((n, N_ORIGINS, 3))
    origins[:, 1:] = frames[:, :, :3, 3]
    z = frames[:, :, :3, 2]                                # (N, 7, 3)
    corners = origins[:, 1:] - params.r[None, :, None] * z  # P_i = O_i - r_i z_i
    path = np.empty((n, N_PATH, 3))
    path[:, 0::2] = origins
    path[:, 1::2] = corners
    margin = limit_margin(params, qa)
    pose = ArmPose(origins=origins, path=path, axes=z[:, :6], tool=origins[:, -1], margin=margin,
                   colours=limit_colour(margin))
    if batched:
        return pose
    return ArmPose(*(getattr(pose, f)[0] for f in ("origins", "path", "axes", "tool", "margin", "colours")))


def trail_alpha(n: int) -> np.ndarray:
    """Alphas (n,) of a fading trail, oldest first: linear from TRAIL_ALPHA_MIN to 1."""
    if n < 0:
        raise ValueError(f"n: must be >= 0, got {n}")
    if n == 1:
        return np.ones(1)
    return np.linspace(TRAIL_ALPHA_MIN, 1.0, n)


def sample_indices(n: int, max_points: int) -> np.ndarray:
    """At most ``max_points`` (>= 2) indices into n items, evenly spread, first and last kept."""
    if max_points < 2:
        raise ValueError(f"max_points: must be >= 2, got {max_points}")
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.rint(np.linspace(0, n - 1, max_points)).astype(int))


def tool_path(params: ArmParams, positions, max_points: int = 200) -> np.ndarray:
    """Tool positions O_E (K', 3) [m] of a planned motion's joint positions (K, 6) [rad],
    thinned to at most ``max_points`` evenly spread samples (first and last kept)."""
    qa, _ = joint_array(positions, "positions")
    return tool_position(params, qa[sample_indices(qa.shape[0], max_points)])
