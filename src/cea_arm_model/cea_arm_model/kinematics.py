"""Geometric and kinematic model: MDH transforms, link frames, Jacobians, orientations.

Frames: R_0 the base, R_1..R_6 the links, R_E the tool. Every result is expressed in
frame 0 unless its name says otherwise. Functions marked [batch] accept ``q`` of shape
(6,) or (N, 6) and return results with the same leading axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import joint_array, rotation_matrix
from .params import ArmParams

N_FRAMES = 7  # R_1..R_6 and R_E


def mdh_transform(alpha, d, theta, r) -> np.ndarray:
    """g_(i-1),i = Rot_x(alpha) Trans_x(d) Rot_z(theta) Trans_z(r), shape (..., 4, 4).

    Arguments broadcast against each other; angles [rad], lengths [m].
    """
    alpha, d, theta, r = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (alpha, d, theta, r)))
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    g = np.zeros(alpha.shape + (4, 4))
    g[..., 0, 0] = ct
    g[..., 0, 1] = -st
    g[..., 0, 3] = d
    g[..., 1, 0] = ca * st
    g[..., 1, 1] = ca * ct
    g[..., 1, 2] = -sa
    g[..., 1, 3] = -r * sa
    g[..., 2, 0] = sa * st
    g[..., 2, 1] = sa * ct
    g[..., 2, 2] = ca
    g[..., 2, 3] = r * ca
    g[..., 3, 3] = 1.0
    return g


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (size 3) with broadcasting; a lighter ``np.cross``."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _link_frames(params: ArmParams, q: np.ndarray) -> np.ndarray:
    """g_0i for i = 1..6, E from q (N, 6): shape (N, 7, 4, 4)."""
    n = q.shape[0]
    theta = np.concatenate([q, np.zeros((n, 1))], axis=1) + params.theta_offset
    local = mdh_transform(params.alpha, params.d, theta, params.r)  # (N, 7, 4, 4)
    frames = np.empty_like(local)
    frames[:, 0] = local[:, 0]
    for i in range(1, N_FRAMES):
        frames[:, i] = frames[:, i - 1] @ local[:, i]
    return frames


def link_frames(params: ArmParams, q) -> np.ndarray:
    """Poses g_0i of frames R_1..R_6 and R_E in frame 0, shape (7, 4, 4) [batch]."""
    qa, batched = joint_array(q)
    frames = _link_frames(params, qa)
    return frames if batched else frames[0]


def forward_kinematics(params: ArmParams, q) -> np.ndarray:
    """Tool pose g_0E (4, 4) [batch]: rotation R_0E and position p_0E [m] in frame 0."""
    qa, batched = joint_array(q)
    g = _link_frames(params, qa)[:, -1]
    return g if batched else g[0]


def tool_position(params: ArmParams, q) -> np.ndarray:
    """p_0E [m] in frame 0, shape (3,) [batch]."""
    g = forward_kinematics(params, q)
    return g[..., :3, 3]


def _jacobian_from_frames(frames: np.ndarray) -> np.ndarray:
    """Geometric Jacobian at O_E from frames (N, 7, 4, 4): (N, 6, 6), linear rows first."""
    z = frames[:, :6, :3, 2]  # (N, 6, 3) joint axes z_i
    p = frames[:, :6, :3, 3]  # (N, 6, 3) origins O_i
    pe = frames[:, 6, :3, 3]  # (N, 3)
    jv = cross3(z, pe[:, None, :] - p)  # (N, 6, 3)
    return np.concatenate([np.swapaxes(jv, 1, 2), np.swapaxes(z, 1, 2)], axis=1)


def jacobian(params: ArmParams, q) -> np.ndarray:
    """Geometric Jacobian at O_E in frame 0, (6, 6) [batch]: rows (v_x, v_y, v_z, w_x, w_y, w_z).

    Column i is ``[z_i x (p_E - p_i); z_i]`` (all joints revolute).
    """
    qa, batched = joint_array(q)
    j = _jacobian_from_frames(_link_frames(params, qa))
    return j if batched else j[0]


def com_positions_from_frames(params: ArmParams, frames: np.ndarray) -> np.ndarray:
    """Centres of mass G_i in frame 0 from frames (N, 7, 4, 4): (N, 6, 3) [m]."""
    rot = frames[:, :6, :3, :3]
    return frames[:, :6, :3, 3] + np.einsum("nbij,bj->nbi", rot, params.com)


def com_jacobians_from_frames(params: ArmParams, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jv_Gi (N, 6, 3, 6) and Jw_i (N, 6, 3, 6) from frames; column j > i is zero."""
    n = frames.shape[0]
    z = frames[:, :6, :3, 2]  # (N, 6 joints, 3)
    p = frames[:, :6, :3, 3]
    pg = com_positions_from_frames(params, frames)  # (N, 6 bodies, 3)
    # lever[n, body, joint] = G_body - O_joint
    lever = pg[:, :, None, :] - p[:, None, :, :]
    cols = cross3(z[:, None, :, :], lever)  # (N, body, joint, 3)
    mask = np.tril(np.ones((6, 6)))[None, :, :, None]  # joint j moves body i iff j <= i
    jv = np.swapaxes(cols * mask, 2, 3)  # (N, body, 3, joint)
    jw = np.swapaxes(np.broadcast_to(z[:, None, :, :], (n, 6, 6, 3)) * mask, 2, 3)
    return jv, jw


def com_jacobians(params: ArmParams, q) -> tuple[np.ndarray, np.ndarray]:
    """Centre-of-mass Jacobians in frame 0: Jv_Gi (6, 3, 6), Jw_i (6, 3, 6) [batch].

    Leading axis (after the batch) is the body i = 1..6; column j is zero for j > i.
    """
    qa, batched = joint_array(q)
    jv, jw = com_jacobians_from_frames(params, _link_frames(params, qa))
    return (jv, jw) if batched else (jv[0], jw[0])


def rotation_to_axis_angle(rot) -> tuple[np.ndarray, np.ndarray]:
    """Inverse Rodrigues: R (3, 3) or (N, 3, 3) -> unit axis n (3,), angle phi in [0, pi].

    phi = 0: the axis is undefined; (0, 0, 1) is returned. phi = pi: the axis is taken
    from R + I (sign chosen with its largest component positive).
    """
    rot = rotation_matrix(rot)
    single = rot.ndim == 2
    rr = rot[None] if single else rot.reshape(-1, 3, 3)
    tr = np.trace(rr, axis1=1, axis2=2)
    cos_phi = np.clip((tr - 1.0) / 2.0, -1.0, 1.0)
    vee = np.stack([rr[:, 2, 1] - rr[:, 1, 2], rr[:, 0, 2] - rr[:, 2, 0], rr[:, 1, 0] - rr[:, 0, 1]], axis=1)
    sin_phi = np.linalg.norm(vee, axis=1) / 2.0
    phi = np.arctan2(sin_phi, cos_phi)
    axis = np.zeros_like(vee)
    axis[:, 2] = 1.0
    regular = sin_phi > 1e-9
    axis[regular] = vee[regular] / (2.0 * sin_phi[regular, None])
    near_pi = ~regular & (cos_phi < 0.0)
    if np.any(near_pi):
        b = (rr[near_pi] + np.eye(3)) / 2.0  # = n n^T at phi = pi
        k = np.argmax(np.diagonal(b, axis1=1, axis2=2), axis=1)
        col = b[np.arange(b.shape[0]), :, k]
        axis[near_pi] = col / np.linalg.norm(col, axis=1, keepdims=True)
        phi[near_pi] = np.pi
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    if single:
        return axis[0], phi[0]
    return axis.reshape(rot.shape[:-2] + (3,)), phi.reshape(rot.shape[:-2])


def axis_angle_to_rotation(axis, phi) -> np.ndarray:
    """Rodrigues: unit axis (3,) or (N, 3), angle [rad] -> R (3, 3) or (N, 3, 3)."""
    n = np.asarray(axis, dtype=float)
    phi = np.asarray(phi, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    k = np.zeros(n.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2] = -n[..., 2], n[..., 1]
    k[..., 1, 0], k[..., 1, 2] = n[..., 2], -n[..., 0]
    k[..., 2, 0], k[..., 2, 1] = -n[..., 1], n[..., 0]
    s, c = np.sin(phi)[..., None, None], np.cos(phi)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def rotation_to_euler_zxz(rot) -> np.ndarray:
    """ZXZ Euler angles (psi, theta, phi) with R = Rz(psi) Rx(theta) Rz(phi), theta in [0, pi].

    At theta = 0 or pi (gimbal lock) psi is set to 0 and phi carries the whole turn.
    Shape (3,) or (N, 3) [rad].
    """
    rot = rotation_matrix(rot)
    theta = np.arccos(np.clip(rot[..., 2, 2], -1.0, 1.0))
    s = np.sin(theta)
    psi = np.arctan2(rot[..., 0, 2], -rot[..., 1, 2])
    phi = np.arctan2(rot[..., 2, 0], rot[..., 2, 1])
    locked = s < 1e-9
    if np.any(locked):
        # R = Rz(psi +/- phi): keep psi = 0 and read phi from the top-left block.
        sign = np.where(rot[..., 2, 2] > 0, 1.0, -1.0)
        phi_locked = np.arctan2(sign * rot[..., 1, 0], rot[..., 0, 0])
        psi = np.where(locked, 0.0, psi)
        phi = np.where(locked, phi_locked, phi)
    return np.stack([psi, theta, phi], axis=-1)


def euler_zxz_to_rotation(angles) -> np.ndarray:
    """R = Rz(psi) Rx(theta) Rz(phi) from (psi, theta, phi), shape (3,) or (N, 3) [rad]."""
    a = np.asarray(angles, dtype=float)
    psi, theta, phi = a[..., 0], a[..., 1], a[..., 2]
    zero = np.zeros_like(psi)
    one = np.ones_like(psi)

    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)], -2)

    c, s = np.cos(theta), np.sin(theta)
    rx = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, c, -s], -1), np.stack([zero, s, c], -1)], -2)
    return rz(psi) @ rx @ rz(phi)


@dataclass(frozen=True)
class Manipulability:
    """Velocity ellipsoid of Jv (3 x 6): semi-axes ``singular_values`` (3,) [m/s per rad/s]
    along the columns of ``axes`` (3, 3) in frame 0, and the volume measure
    ``w = sqrt(det(Jv Jv^T)) = sigma1 sigma2 sigma3``."""

    singular_values: np.ndarray
    axes: np.ndarray
    w: float


def velocity_manipulability(params: ArmParams, q) -> Manipulability:
    """SVD of the linear Jacobian Jv at O_E; a single configuration q (6,)."""
    qa, _ = joint_array(q, allow_batch=False)
    jv = jacobian(params, qa[0])[:3]
    u, s, _ = np.linalg.svd(jv)
    return Manipulability(singular_values=s, axes=u, w=float(np.prod(s)))
