"""Quaternions and poses in the thesis' convention ``[x, y, z, qw, qx, qy, qz]`` (scalar-first quaternions).

Batched torch ``(..., 4)`` / ``(B, 7)`` versions for the boundaries (start sampling, goal errors, the
controllers' frames); the simulator's hot path has its own in Warp. ``pytorch_kinematics.transforms``
supplies the matrix conversions; its ``quaternion_to_axis_angle`` is not used for :func:`quat_to_rotvec`
because it does not take the shorter of ``q`` and ``-q`` and divides by ``sin(θ/2)/θ`` instead of keeping
the exact small-angle limit ``2/w``.
"""

from __future__ import annotations

import numpy as np
import pytorch_kinematics.transforms as tf
import torch


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product of (..., 4) scalar-first quaternions."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def quat_from_rotvec(rv: torch.Tensor) -> torch.Tensor:
    """(..., 3) rotation vectors [rad] -> (..., 4) unit quaternions."""
    angle = rv.norm(dim=-1, keepdim=True)
    half = 0.5 * angle
    k = torch.where(angle > 1e-12, torch.sin(half) / angle.clamp_min(1e-12), 0.5 - angle**2 / 48)
    return torch.cat([torch.cos(half), rv * k], -1)


def quat_angle(q: torch.Tensor) -> torch.Tensor:
    """(...,) rotation angle [rad] of (..., 4) unit quaternions (the orientation error to identity)."""
    return 2.0 * torch.atan2(q[..., 1:].norm(dim=-1), q[..., 0].abs())


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate (..., 3) vectors by (..., 4) scalar-first unit quaternions."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def rotate_np(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) vectors by (..., 4) scalar-first quaternions (numpy, broadcasting)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_to_rotvec(quat: torch.Tensor) -> torch.Tensor:
    """Rotation vectors ``(..., 3)`` (axis times angle, rad, ``|r| <= pi``) of unit quaternions ``(..., 4)``.

    ``q`` and ``-q`` give the same vector (the shorter rotation).
    """
    quat = torch.where(quat[..., :1] < 0, -quat, quat)
    v = quat[..., 1:]
    s = v.norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(s, quat[..., :1])
    # angle / s -> 2 / w as s -> 0: the series keeps the small-angle limit exact without dividing by 0
    small = s < 1e-8
    scale = torch.where(small, 2.0 / quat[..., :1], angle / torch.where(small, torch.ones_like(s), s))
    return v * scale


def pose_from_matrix(T: torch.Tensor) -> torch.Tensor:
    """Homogeneous transforms ``(B, 4, 4)`` → poses ``(B, 7)`` ``[x, y, z, qw, qx, qy, qz]`` with ``qw >= 0``."""
    quat = tf.matrix_to_quaternion(T[:, :3, :3])
    quat = torch.where(quat[:, :1] < 0, -quat, quat)
    return torch.cat([T[:, :3, 3], quat], dim=-1)


def matrix_from_pose(x: torch.Tensor) -> torch.Tensor:
    """Poses ``(B, 7)`` (unit quaternion, scalar first) → homogeneous transforms ``(B, 4, 4)``."""
    T = torch.zeros(x.shape[0], 4, 4, dtype=x.dtype, device=x.device)
    T[:, :3, :3] = tf.quaternion_to_matrix(x[:, 3:])
    T[:, :3, 3] = x[:, :3]
    T[:, 3, 3] = 1.0
    return T
