"""The controlled end-effector frame C and the force-torque sensor frame S, both fixed to the flange frame E."""

from __future__ import annotations

import torch


def skew(r: torch.Tensor) -> torch.Tensor:
    """``[r]x`` ``(B, 3, 3)`` of ``r`` ``(B, 3)``."""
    z = torch.zeros_like(r[:, 0])
    return torch.stack([z, -r[:, 2], r[:, 1], r[:, 2], z, -r[:, 0], -r[:, 1], r[:, 0], z], dim=-1).view(-1, 3, 3)


def offset_jacobian(J_E: torch.Tensor, r_B: torch.Tensor) -> torch.Tensor:
    """Jacobian ``(B, 6, n)`` at a point offset by ``r_B`` ``(B, 3)`` (base frame, m) from the Jacobian's origin.

    ``v_C = v_E + omega x r`` so the linear rows become ``J_v - [r]x J_w``.
    """
    J = J_E.clone()
    J[:, :3] = J_E[:, :3] - skew(r_B) @ J_E[:, 3:]
    return J


def controlled_frame(T_B_E: torch.Tensor, J_E: torch.Tensor, T_E_C: torch.Tensor | None):
    """Pose ``T_B_C`` ``(B, 4, 4)`` and Jacobian ``J_C`` ``(B, 6, n)`` of the controlled frame C.

    ``T_E_C`` ``(4, 4)`` places C in the end-effector frame E; ``None`` means C = E.
    """
    if T_E_C is None:
        return T_B_E, J_E
    T_B_C = T_B_E @ T_E_C
    return T_B_C, offset_jacobian(J_E, T_B_C[:, :3, 3] - T_B_E[:, :3, 3])


def wrench_to_base(f_S: torch.Tensor, T_B_E: torch.Tensor, T_E_S: torch.Tensor | None,
                   p_B_C: torch.Tensor) -> torch.Tensor:
    """A sensor wrench ``[f, tau]`` ``(B, 6)`` (N, N m) in S about S's origin → base axes about C's origin ``p_B_C`` ``(B, 3)``.

    ``tau_C = tau_S + (p_S - p_C) x f``. ``T_E_S`` ``(4, 4)`` places S in E (``None``: S = E).
    """
    T_B_S = T_B_E if T_E_S is None else T_B_E @ T_E_S
    R = T_B_S[:, :3, :3]
    f = (R @ f_S[:, :3, None])[..., 0]
    tau = (R @ f_S[:, 3:, None])[..., 0] + torch.linalg.cross(T_B_S[:, :3, 3] - p_B_C, f, dim=-1)
    return torch.cat([f, tau], dim=-1)


def wrench_to_sensor(f_B: torch.Tensor, p_B: torch.Tensor, T_B_E: torch.Tensor,
                     T_E_S: torch.Tensor | None) -> torch.Tensor:
    """Inverse of :func:`wrench_to_base`: a base-axes wrench ``(B, 6)`` about ``p_B`` ``(B, 3)`` → S axes about S."""
    T_B_S = T_B_E if T_E_S is None else T_B_E @ T_E_S
    R = T_B_S[:, :3, :3]
    f = f_B[:, :3]
    tau_S_B = f_B[:, 3:] + torch.linalg.cross(p_B - T_B_S[:, :3, 3], f, dim=-1)
    Rt = R.transpose(-1, -2)
    return torch.cat([(Rt @ f[..., None])[..., 0], (Rt @ tau_S_B[..., None])[..., 0]], dim=-1)
