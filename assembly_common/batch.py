"""Small batched tensor helpers shared by the demonstrators, the skill rollouts and the controllers."""

from __future__ import annotations

import torch


def clip_norm(v: torch.Tensor, limit: float | torch.Tensor) -> torch.Tensor:
    """Rows of ``v`` ``(B, k)`` scaled down to norm ``limit`` where longer (a float or ``(B,)``, v's units).

    Rows within the limit are returned unchanged (the scale is clamped to exactly 1).
    """
    if isinstance(limit, torch.Tensor) and limit.ndim == 1:
        limit = limit[:, None]
    n = v.norm(dim=1, keepdim=True).clamp_min(1e-12)
    return v * (limit / n).clamp(max=1.0)
