"""Joint position servos of a motion-actuated robot: a stiff 2nd-order loop per joint, batched.

The controller's command reaches the servo ``latency_cycles`` control cycles after it was sent; the driver
interpolates linearly from the previous set point over one control period and feeds its slope forward:

    q_ddot = omega² (q_set(t) - q) + 2 zeta omega (q_set_dot - q_dot),   omega = 2 pi bandwidth_hz

integrated semi-implicitly at ``substeps`` per control period, with velocity and position limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class ServoConfig:
    """Inner joint loop: ``bandwidth_hz`` (Hz), ``damping_ratio``, integration ``substeps`` per control cycle,
    command ``latency_cycles`` (>= 0)."""

    bandwidth_hz: float = 20.0
    damping_ratio: float = 1.0
    substeps: int = 8
    latency_cycles: int = 1

    def __post_init__(self):
        if not (math.isfinite(self.bandwidth_hz) and self.bandwidth_hz > 0):
            raise ValueError(f"bandwidth_hz must be > 0, got {self.bandwidth_hz!r}")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio > 0):
            raise ValueError(f"damping_ratio must be > 0, got {self.damping_ratio!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"substeps must be an int >= 1, got {self.substeps!r}")
        if not (isinstance(self.latency_cycles, int) and self.latency_cycles >= 0):
            raise ValueError(f"latency_cycles must be an int >= 0, got {self.latency_cycles!r}")


@dataclass(frozen=True)
class ServoState:
    """``q``, ``q_dot`` ``(B, n)`` actual joint state; ``q_set`` ``(B, n)`` the set point in force;
    ``pending`` ``(L, B, n)`` commands still in transit (oldest first)."""

    q: torch.Tensor
    q_dot: torch.Tensor
    q_set: torch.Tensor
    pending: torch.Tensor


def servo_init(q: torch.Tensor, config: ServoConfig) -> ServoState:
    """Servos at rest at ``q`` ``(B, n)``; the commands in transit equal ``q``."""
    pending = q[None].repeat(config.latency_cycles, 1, 1)
    return ServoState(q=q.clone(), q_dot=torch.zeros_like(q), q_set=q.clone(), pending=pending)


def servo_step(state: ServoState, q_cmd: torch.Tensor, period: float, config: ServoConfig, lower: torch.Tensor,
               upper: torch.Tensor, velocity_limit: torch.Tensor) -> ServoState:
    """Advance all servos by one control ``period`` (s) after receiving ``q_cmd`` ``(B, n)`` (rad).

    ``lower``/``upper``/``velocity_limit`` ``(n,)`` are the joint limits (rad, rad/s).
    """
    if config.latency_cycles > 0:
        pending = torch.cat([state.pending, q_cmd[None]], dim=0)
        target, pending = pending[0], pending[1:]
    else:
        target, pending = q_cmd, state.pending
    w = 2.0 * math.pi * config.bandwidth_hz
    h = period / config.substeps
    start = state.q_set
    slope = (target - start) / period
    q, qd = state.q, state.q_dot
    for s in range(config.substeps):
        q_set = start + slope * (h * (s + 1))
        qdd = w * w * (q_set - q) + 2.0 * config.damping_ratio * w * (slope - qd)
        qd = torch.clamp(qd + h * qdd, -velocity_limit, velocity_limit)
        q_new = q + h * qd
        q = torch.minimum(torch.maximum(q_new, lower), upper)
        qd = torch.where(q != q_new, torch.zeros_like(qd), qd)
    return ServoState(q=q, q_dot=qd, q_set=target, pending=pending)
