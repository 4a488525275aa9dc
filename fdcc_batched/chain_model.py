"""Adapter over :mod:`fdcc_batched`: pose, Jacobian and virtual inertia of a robot batch in one call.

float64 robots use the fused Warp kernel (:class:`~fdcc_batched.fused.FusedFD`, one thread per robot);
float32 robots the eager pytorch-kinematics path. Both return the same quantities.
"""

from __future__ import annotations

import torch

from .fused import FusedFD
from .robot import Robot
from .virtual_model import LinkMassModel, VirtualModel, crba, virtual_body_inertias


class ChainModel:
    """``(T_B_E, J, H)`` at ``q`` for one robot and virtual model.

    Args:
        robot: the robot (its dtype and device are used).
        model: virtual model of the inertia ``H``: end-effector dominance (eq. 4.7, 5.1) or cartesian_controllers'
            link masses.
        fused: use the fused Warp kernel (float64 only); ``None`` picks it whenever possible.
    """

    def __init__(self, robot: Robot, model: VirtualModel | LinkMassModel, fused: bool | None = None):
        self.robot = robot
        self.model = model
        can_fuse = robot.dtype == torch.float64
        if fused and not can_fuse:
            raise ValueError(f"the fused Warp path needs a float64 robot, got {robot.dtype}")
        self.fused = can_fuse if fused is None else fused
        self._bodies = virtual_body_inertias(robot.spec, model)
        self._fd = FusedFD(robot, bodies=self._bodies) if self.fused else None

    def __call__(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``T_B_E`` ``(B, 4, 4)``, ``J`` ``(B, 6, n)`` (base frame, at E, linear rows first), ``H`` ``(B, n, n)``."""
        if self._fd is not None:
            return self._fd.kinematics_and_inertia(q)
        kin = self.robot.kinematics(q)
        return kin.T_B_E, kin.J, crba(kin.R, kin.p, kin.z, self._bodies)
