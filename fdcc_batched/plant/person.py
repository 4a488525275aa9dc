"""Scripted external wrenches of a person on the tool handle (section 5.2.8, 5.2.9)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HandleProfile:
    """A piecewise-linear force profile ``F(t)`` (N, base frame) a person applies at the handle.

    Attributes:
        times: ``(P,)`` increasing knot times (s).
        forces: ``(P, 3)`` force at each knot (N); constant before the first and after the last knot.
    """

    times: tuple
    forces: tuple

    def __post_init__(self):
        t = np.asarray(self.times, float)
        f = np.asarray(self.forces, float)
        if t.ndim != 1 or len(t) < 1 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ValueError(f"times must be a strictly increasing list of finite seconds, got {self.times!r}")
        if f.shape != (len(t), 3) or not np.all(np.isfinite(f)):
            raise ValueError(f"forces must be {len(t)} finite 3-vectors (N), got shape {f.shape}")

    def force(self, t: float) -> np.ndarray:
        """``(3,)`` force (N) at time ``t`` (s)."""
        t_k = np.asarray(self.times, float)
        f_k = np.asarray(self.forces, float)
        return np.array([np.interp(t, t_k, f_k[:, i]) for i in range(3)])


def trapezoid(force, t_on: float, t_full: float, t_release: float, t_off: float) -> HandleProfile:
    """Ramp to ``force`` ``(3,)`` (N) between ``t_on`` and ``t_full``, hold, ramp down to zero by ``t_off`` (s)."""
    z = (0.0, 0.0, 0.0)
    f = tuple(float(v) for v in force)
    return HandleProfile(times=(t_on, t_full, t_release, t_off), forces=(z, f, f, z))
