"""Poses ``x = [p, qw, qx, qy, qz]`` ``(B, 7)`` and the axis-angle pose error of Algorithm 1, steps 2-6."""

from __future__ import annotations

import torch
import pytorch_kinematics.transforms as tf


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


def quaternion_log(quat: torch.Tensor) -> torch.Tensor:
    """Rotation vector ``r`` ``(B, 3)`` (axis times angle in rad, ``|r| <= pi``) of unit quaternions ``(B, 4)``."""
    quat = torch.where(quat[:, :1] < 0, -quat, quat)
    v = quat[:, 1:]
    s = v.norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(s, quat[:, :1])
    # angle / s -> 2 / w as s -> 0: the series keeps the small-angle limit exact without dividing by 0
    small = s < 1e-8
    scale = torch.where(small, 2.0 / quat[:, :1], angle / torch.where(small, torch.ones_like(s), s))
    return v * scale


def pose_error(x_d: torch.Tensor, T: torch.Tensor) -> torch.Tensor:
    """``Delta x = x^d - x`` ``(B, 6)``: position difference and the axis-angle of ``Delta R = R^d R^-1``.

    Algorithm 1 steps 4-6; the rotation part is expressed in the base frame (m, rad).

    Args:
        x_d: ``(B, 7)`` target poses.
        T: ``(B, 4, 4)`` current poses ``T_B_C`` of the controlled frame.
    """
    quat = tf.matrix_to_quaternion(T[:, :3, :3])
    dq = tf.quaternion_multiply(x_d[:, 3:], tf.quaternion_invert(quat))
    return torch.cat([x_d[:, :3] - T[:, :3, 3], quaternion_log(dq)], dim=-1)
