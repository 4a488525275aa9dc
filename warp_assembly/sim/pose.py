"""Pose helpers in the thesis' convention ``[x, y, z, qw, qx, qy, qz]`` (scalar-first quaternions).

Torch versions are batched ``(..., 4)``; they are used at the boundary (start sampling, goal errors),
never on the simulator's hot path, which stays in Warp.
"""

from __future__ import annotations

import numpy as np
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
