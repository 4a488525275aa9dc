"""Confidence intervals of success rates by a two-level bootstrap: training seeds, then starts within them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Rate:
    """A success rate with its 95 % interval; ``n`` rollouts over ``seeds`` training seeds."""

    value: float
    low: float
    high: float
    n: int
    seeds: int

    def __str__(self) -> str:
        return f"{100 * self.value:.1f} % [{100 * self.low:.1f}, {100 * self.high:.1f}]"

    def overlaps(self, other: Rate) -> bool:
        """Whether the two 95 % intervals overlap (no evidence of a difference at this size)."""
        return self.low <= other.high and other.low <= self.high


def bootstrap_rate(successes: Sequence[np.ndarray], n_boot: int = 2000, seed: int = 0,
                   level: float = 0.95) -> Rate:
    """Mean success of ``successes`` (one boolean array of rollouts per training seed) with a bootstrap CI.

    Each replicate draws the seeds with replacement and then, within each drawn seed, its rollouts with
    replacement, so the interval covers both the training-seed spread and the finite number of starts.
    With one seed it is the ordinary bootstrap over starts. ``level`` is the two-sided coverage.
    """
    groups = [np.asarray(s, dtype=float).reshape(-1) for s in successes if len(s)]
    if not groups:
        raise ValueError("bootstrap_rate needs at least one non-empty group of rollouts")
    rng = np.random.default_rng(seed)
    value = float(np.mean([g.mean() for g in groups]))
    reps = np.empty(n_boot)
    for b in range(n_boot):
        picks = rng.integers(0, len(groups), len(groups))
        reps[b] = np.mean([groups[i][rng.integers(0, len(groups[i]), len(groups[i]))].mean() for i in picks])
    lo, hi = np.quantile(reps, [(1 - level) / 2, (1 + level) / 2])
    return Rate(value, float(lo), float(hi), sum(len(g) for g in groups), len(groups))


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman rank correlation of two equal-length sequences (ties get average ranks); NaN if constant."""
    from scipy.stats import spearmanr

    if len(x) < 2:
        return float("nan")
    return float(spearmanr(x, y).statistic)
