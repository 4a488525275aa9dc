"""Simple open-loop strategies for the simulator's main job and tests: push, push + wiggle.

Pure batched functions of the observed pose; the human-like demonstrators live in
``warp_assembly.demos``.
"""

from __future__ import annotations

import math

import torch

from assembly_common.pose import quat_rotate


def push_wrench(x: torch.Tensor, force: float, axis: tuple | None = None, aim_stiffness: float = 0.0,
                aim_point: tuple = (0.0, 0.0, 0.0)) -> torch.Tensor:
    """(B, 6) wrench pushing A's origin towards the goal with ``force`` N.

    ``x``: (B, 7) poses. With ``axis`` (3,) the push is along that fixed direction (the insertion
    axis), plus an aiming force ``-aim_stiffness * offset`` (N/m, clipped to ``force``) on the offset
    across the axis of ``aim_point`` (3,) m in A (e.g. a peg's tip, which is what a person lines up);
    without ``axis`` the push is along ``-x[:, :3] / ||x[:, :3]||``.
    """
    B = x.shape[0]
    f = torch.zeros(B, 6, dtype=x.dtype, device=x.device)
    p = x[:, :3] + quat_rotate(x[:, 3:], torch.tensor(aim_point, dtype=x.dtype, device=x.device).expand(B, 3))
    if axis is not None:
        a = torch.tensor(axis, dtype=x.dtype, device=x.device)
        across = p - (p @ a)[:, None] * a
        aim = -aim_stiffness * across
        aim = aim * (force / aim.norm(dim=1, keepdim=True).clamp_min(force)).clamp(max=1.0)
        f[:, :3] = force * a + aim
    else:
        f[:, :3] = -force * x[:, :3] / x[:, :3].norm(dim=1, keepdim=True).clamp_min(1e-6)
    return f


def wiggle_torque(t: float, batch: int, amplitude: float, frequency: float, axes: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
                  device: str = "cpu") -> torch.Tensor:
    """(B, 6) wrench with a sinusoidal torque of ``amplitude`` N m at ``frequency`` Hz, cycling through
    ``axes`` with a quarter period of phase between them (a circular wiggle for two orthogonal axes)."""
    f = torch.zeros(batch, 6, device=device)
    for k, ax in enumerate(axes):
        phase = 2 * math.pi * frequency * t + k * math.pi / 2
        f[:, 3:] += amplitude * math.sin(phase) * torch.tensor(ax, device=device)
    return f
