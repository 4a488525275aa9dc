"""The frames of a skill controller (thesis section 3.4.1, Fig. 3.19): skill inputs from the robot, robot
setpoints from the skill.

Frames: B robot base, E end effector (flange), A active part (held), O passive part (assembly origin),
A_o at A's origin with O's orientation. Transforms are ``(B, 4, 4)`` homogeneous matrices ``T_to_from``
(eq. 3.23); poses ``x`` are ``(B, 7)`` ``[p, qw, qx, qy, qz]``, twists ``[v, omega]`` and wrenches ``[f, tau]``.
"""

from __future__ import annotations

import torch

from assembly_common.pose import pose_from_matrix


def invert(T: torch.Tensor) -> torch.Tensor:
    """``(B, 4, 4)`` inverse of rigid transforms (eq. 3.24)."""
    R = T[..., :3, :3]
    Ti = torch.zeros_like(T)
    Ti[..., :3, :3] = R.transpose(-1, -2)
    Ti[..., :3, 3] = -(R.transpose(-1, -2) @ T[..., :3, 3:])[..., 0]
    Ti[..., 3, 3] = 1.0
    return Ti


def part_pose(T_B_E: torch.Tensor, T_E_A: torch.Tensor, T_B_O: torch.Tensor) -> torch.Tensor:
    """Skill input ``x`` ``(B, 7)``: pose of A in O, ``T_O_A = T_O_B T_B_E T_E_A`` (eq. 3.27).

    ``T_B_E`` ``(B, 4, 4)`` from forward kinematics, ``T_E_A`` ``(4, 4)`` or ``(B, 4, 4)`` the grasp,
    ``T_B_O`` ``(4, 4)`` or ``(B, 4, 4)`` the passive part in the base (the controller's belief).
    """
    return pose_from_matrix(invert(T_B_O).expand_as(T_B_E) @ T_B_E @ T_E_A.expand_as(T_B_E))


def part_twist(T_B_E: torch.Tensor, twist_E: torch.Tensor, T_E_A: torch.Tensor, T_B_O: torch.Tensor) -> torch.Tensor:
    """Skill input ``x_dot`` ``(B, 6)``: twist ``[v, omega]`` of A's origin in O's axes (eq. 3.28).

    ``twist_E = J q_dot`` ``(B, 6)`` is the end effector's twist in base axes at E's origin. The thesis'
    eq. 3.28 writes the same as ``v_A = v_E + omega x r`` with ``r`` from E to A, rotated into O.
    """
    R_O_B = T_B_O[..., :3, :3].transpose(-1, -2).expand(T_B_E.shape[0], 3, 3)
    r = (T_B_E[:, :3, :3] @ T_E_A.expand_as(T_B_E)[:, :3, 3:])[..., 0]
    v = twist_E[:, :3] + torch.linalg.cross(twist_E[:, 3:], r, dim=-1)
    return torch.cat([(R_O_B @ v[..., None])[..., 0], (R_O_B @ twist_E[:, 3:, None])[..., 0]], dim=-1)


def skill_wrench_to_flange(f_h: torch.Tensor, T_B_E: torch.Tensor, T_E_A: torch.Tensor,
                           T_B_O: torch.Tensor) -> torch.Tensor:
    """Robot setpoint ``f^d = ^E f^h`` ``(B, 6)``: the skill wrench ``f_h`` ``(B, 6)`` (A_o, about A) as the
    equivalent wrench in E's axes about E's origin (eq. 3.25, ``^E R_A_o = ^E R_B ^B R_O``)."""
    R_E_Ao = T_B_E[:, :3, :3].transpose(-1, -2) @ T_B_O[..., :3, :3].expand(T_B_E.shape[0], 3, 3)
    r = T_E_A.expand_as(T_B_E)[:, :3, 3]
    f = (R_E_Ao @ f_h[:, :3, None])[..., 0]
    # eq. 3.25's lower-left block -R eps r^ with r from A to E in A_o axes is r_E_A x (R f) in E's axes:
    # the force's point of action moves from A to E
    tau = (R_E_Ao @ f_h[:, 3:, None])[..., 0] + torch.linalg.cross(r, f, dim=-1)
    return torch.cat([f, tau], dim=-1)


def skill_wrench_to_base(f_h: torch.Tensor, T_B_O: torch.Tensor) -> torch.Tensor:
    """The skill wrench ``f_h`` ``(B, 6)`` in base axes, still about A's origin: ``[R_B_O f, R_B_O tau]``.

    This is the target of an FDCC whose controlled frame is A (``T_E_C = T_E_A``): ``J_A^T`` of it equals
    ``J_E^T`` of eq. 3.25's ``f^d`` (tested), and the virtual damping then acts on A's own twist.
    """
    R = T_B_O[..., :3, :3].expand(f_h.shape[0], 3, 3)
    return torch.cat([(R @ f_h[:, :3, None])[..., 0], (R @ f_h[:, 3:, None])[..., 0]], dim=-1)
