"""The axis-angle pose error of Algorithm 1, steps 2-6, for poses ``x = [p, qw, qx, qy, qz]`` ``(B, 7)``."""

from __future__ import annotations

import pytorch_kinematics.transforms as tf
import torch

from assembly_common.pose import quat_to_rotvec


def pose_error(x_d: torch.Tensor, T: torch.Tensor) -> torch.Tensor:
    """``Delta x = x^d - x`` ``(B, 6)``: position difference and the axis-angle of ``Delta R = R^d R^-1``.

    Algorithm 1 steps 4-6; the rotation part is expressed in the base frame (m, rad).

    Args:
        x_d: ``(B, 7)`` target poses.
        T: ``(B, 4, 4)`` current poses ``T_B_C`` of the controlled frame.
    """
    quat = tf.matrix_to_quaternion(T[:, :3, :3])
    dq = tf.quaternion_multiply(x_d[:, 3:], tf.quaternion_invert(quat))
    return torch.cat([x_d[:, :3] - T[:, :3, 3], quat_to_rotvec(dq)], dim=-1)
