"""Batched particle swarm optimisation: many independent swarms advanced together in one tensor.

Used in section 5.2.5 to find near-singular configurations by minimising Yoshikawa's ``|det J|`` from random
seeds (each swarm converges to its own singular configuration).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
from tqdm import tqdm


@dataclass(frozen=True)
class PSOConfig:
    """Standard (Clerc-Kennedy constricted) PSO parameters.

    Attributes:
        n_particles: particles per swarm.
        iterations: update steps.
        inertia / cognitive / social: weights ``w, c1, c2`` of ``v <- w v + c1 r1 (p_best - x) + c2 r2 (g_best - x)``.
        v_max_fraction: velocity bound as a fraction of ``high - low`` per dimension.
        periodic: wrap positions around the box (joint angles) instead of clamping them onto its faces;
            clamping piles particles up on the bounds, which for ``[-pi, pi]`` are exactly singular for many arms.
    """

    n_particles: int = 24
    iterations: int = 150
    inertia: float = 0.7298
    cognitive: float = 1.49618
    social: float = 1.49618
    v_max_fraction: float = 0.2
    periodic: bool = False

    def __post_init__(self):
        if self.n_particles < 2 or self.iterations < 1:
            raise ValueError(f"PSO needs n_particles >= 2 and iterations >= 1, got {self.n_particles}, {self.iterations}")


@dataclass(frozen=True)
class PSOResult:
    """Per swarm: ``best_x`` ``(S, d)``, ``best_f`` ``(S,)``; ``history`` ``(iterations + 1,)`` median of ``best_f``."""

    best_x: torch.Tensor
    best_f: torch.Tensor
    history: torch.Tensor


def particle_swarm_minimize(
    objective: Callable[[torch.Tensor], torch.Tensor],
    n_swarms: int,
    low: torch.Tensor,
    high: torch.Tensor,
    generator: torch.Generator,
    config: PSOConfig = PSOConfig(),
    progress: bool = False,
) -> PSOResult:
    """Minimise ``objective`` with ``n_swarms`` independent swarms inside the box ``[low, high]``.

    Args:
        objective: maps ``(N, d)`` points to ``(N,)`` values; called once per iteration on all particles.
        n_swarms: number of independent swarms ``S``.
        low, high: ``(d,)`` box bounds.
        generator: the source of randomness (its device is used).
        config: PSO parameters.
        progress: show a tqdm bar.
    """
    if low.shape != high.shape or low.ndim != 1 or not bool((high > low).all()):
        raise ValueError(f"low/high must be (d,) with high > low, got {tuple(low.shape)}, {tuple(high.shape)}")
    S, P, d = n_swarms, config.n_particles, low.shape[0]
    dev, dt = low.device, low.dtype

    def rand(*shape):
        return torch.rand(*shape, generator=generator, dtype=dt, device=generator.device).to(dev)

    span = high - low
    v_max = config.v_max_fraction * span
    x = low + span * rand(S, P, d)
    v = v_max * (2 * rand(S, P, d) - 1)

    def evaluate(points):
        values = objective(points.reshape(S * P, d)).reshape(S, P)
        if values.shape != (S, P):
            raise ValueError(f"objective must return (N,) values, got {tuple(values.shape)}")
        return values

    fx = evaluate(x)
    p_best, p_val = x.clone(), fx.clone()
    g_idx = p_val.argmin(1)
    g_best = p_best[torch.arange(S, device=dev), g_idx]
    g_val = p_val[torch.arange(S, device=dev), g_idx]
    history = [g_val.median()]
    for _ in tqdm(range(config.iterations), desc="PSO", disable=not progress, leave=False):
        v = (config.inertia * v + config.cognitive * rand(S, P, d) * (p_best - x)
             + config.social * rand(S, P, d) * (g_best[:, None] - x))
        v = torch.maximum(torch.minimum(v, v_max), -v_max)
        x = x + v
        x = low + torch.remainder(x - low, span) if config.periodic else torch.maximum(torch.minimum(x, high), low)
        fx = evaluate(x)
        better = fx < p_val
        p_best = torch.where(better[..., None], x, p_best)
        p_val = torch.where(better, fx, p_val)
        g_idx = p_val.argmin(1)
        g_best = p_best[torch.arange(S, device=dev), g_idx]
        g_val = p_val[torch.arange(S, device=dev), g_idx]
        history.append(g_val.median())
    return PSOResult(best_x=g_best, best_f=g_val, history=torch.stack(history))
