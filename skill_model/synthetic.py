"""Synthetic demonstrations with switching, temporally coherent strategies, for tests and benchmarks.

Not a simulator: the active part is a damped point whose velocity follows the wrench. The strategies
(push down, wiggle left-first, wiggle right-first) are ambiguous given one step but coherent over a
segment, which is the situation of section 3.2.4 that needs both memory and a mixture output.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SyntheticDemo:
    """Same arrays as ``warp_assembly.demos.dataset.Demo``: ``x (T, 7)``, ``x_dot (T, 6)``, ``f_h (T, 6)``, ``t (T,)``."""

    x: np.ndarray
    x_dot: np.ndarray
    f_h: np.ndarray
    t: np.ndarray
    meta: dict = field(default_factory=dict)


def synthetic_demos(
    n_demos: int, seed: int, min_steps: int = 300, max_steps: int = 600, dt: float = 0.01, noise: float = 0.2
) -> list[SyntheticDemo]:
    """``n_demos`` demonstrations of ``min_steps``–``max_steps`` steps recorded at ``1/dt`` Hz.

    Each demo is split into segments of 0.3–1.0 s, each with one of three strategies (chosen at random):
    push (``f_z = -5 N``), or a 2 Hz wiggle ``f_x = ±3 N sin``, ``τ_y = ±0.3 N m sin`` of either sign.
    Gaussian noise of ``noise`` (in N / N m) is added to the wrench.
    """
    if n_demos < 1 or not 2 <= min_steps <= max_steps:
        raise ValueError(f"need n_demos >= 1 and 2 <= min_steps <= max_steps; got {n_demos}, {min_steps}, {max_steps}")
    rng = np.random.default_rng(seed)
    demos = []
    for i in range(n_demos):
        steps = int(rng.integers(min_steps, max_steps + 1))
        t = np.arange(steps) * dt
        f_h = np.zeros((steps, 6))
        start = 0
        while start < steps:
            seg = int(rng.integers(int(0.3 / dt), int(1.0 / dt) + 1))
            sl = slice(start, min(start + seg, steps))
            phase = 2 * np.pi * 2.0 * (t[sl] - t[start])
            kind = rng.integers(3)
            if kind == 0:
                f_h[sl, 2] = -5.0
            else:
                sign = 1.0 if kind == 1 else -1.0
                f_h[sl, 0] = sign * 3.0 * np.sin(phase)
                f_h[sl, 4] = sign * 0.3 * np.sin(phase)
                f_h[sl, 2] = -1.0
            start += seg
        f_h += noise * rng.standard_normal(f_h.shape)
        x_dot = np.zeros((steps, 6))
        x_dot[:, :3] = 2e-3 * f_h[:, :3]
        x_dot[:, 3:] = 2e-2 * f_h[:, 3:]
        x = np.zeros((steps, 7))
        x[:, :3] = np.array([0.03, 0.0, 0.01]) + np.cumsum(x_dot[:, :3] * dt, axis=0)
        half_angle = 0.5 * np.cumsum(x_dot[:, 4] * dt)  # small rotation about y
        x[:, 3], x[:, 5] = np.cos(half_angle), np.sin(half_angle)
        demos.append(SyntheticDemo(x=x, x_dot=x_dot, f_h=f_h, t=t, meta={"index": i}))
    return demos
