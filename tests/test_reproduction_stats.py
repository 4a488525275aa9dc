"""reproduction.stats.bootstrap_rate against the exact bootstrap distribution of tiny samples.

The exact distribution is enumerated by brute force: every sequence of drawn seeds and, within each drawn
seed, every sequence of drawn rollouts, each equally likely. The sampled interval's ends must be the exact
distribution's quantiles wherever those are not on the edge of an atom (a discrete distribution's quantile
there depends on a coin toss). An off-by-one in either resampling level (a seed or a rollout that can never
be drawn, one draw too few) moves the distribution and with it these quantiles.
"""

import itertools
from fractions import Fraction

import numpy as np
import pytest

from reproduction.stats import bootstrap_rate

N_BOOT = 10000
MARGIN = 0.025  # the exact CDF's distance from a probability checked: 5 sigma of the sampled CDF at N_BOOT


def resample_mean_distribution(group):
    """{mean: probability} of the mean of ``len(group)`` draws with replacement, by enumeration."""
    n = len(group)
    dist = {}
    for idx in itertools.product(range(n), repeat=n):
        m = Fraction(sum(group[i] for i in idx), n)
        dist[m] = dist.get(m, 0) + Fraction(1, n ** n)
    return dist


def two_level_distribution(groups):
    """{replicate: probability} of the two-level bootstrap (seeds, then rollouts within each drawn seed)."""
    k = len(groups)
    per_group = [resample_mean_distribution(g) for g in groups]
    dist = {}
    for picks in itertools.product(range(k), repeat=k):
        sums = {Fraction(0): Fraction(1)}
        for i in picks:  # each drawn seed resamples its rollouts independently
            nxt = {}
            for s, ps in sums.items():
                for m, pm in per_group[i].items():
                    nxt[s + m] = nxt.get(s + m, 0) + ps * pm
            sums = nxt
        for s, p in sums.items():
            dist[s / k] = dist.get(s / k, 0) + p * Fraction(1, k ** k)
    return dist


def atoms(dist):
    """``(value, cdf_below, cdf_above)`` of each atom of ``dist``, in increasing order."""
    out, cdf = [], Fraction(0)
    for x in sorted(dist):
        out.append((float(x), float(cdf), float(cdf + dist[x])))
        cdf += dist[x]
    return out


def exact_quantile(dist, a):
    """The atom holding probability ``a`` and the distance of ``a`` from that atom's edges of the CDF."""
    for x, lo, hi in atoms(dist):
        if a < hi:
            return x, min(a - lo, hi - a)
    raise AssertionError("a must be < 1")


SAMPLES = {
    # one seed: the ordinary bootstrap over starts; the last rollout is the only failure
    "one seed": [[1, 1, 1, 1, 0]],
    # two seeds that disagree; each seed's last rollout differs from the rest
    "two seeds": [[0, 0, 0, 1], [1, 1, 1, 0]],
    # three seeds of different sizes: a seed that can never be drawn changes the spread
    "three seeds": [[0, 0, 1], [1, 1, 1, 0], [0, 1]],
}


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_bootstrap_interval_is_the_exact_bootstrap_quantile(name):
    """Levels are chosen so that an interval's end lands mid-atom: two of the widest atoms below the median
    probe the low end, two above it the high end; the other end is checked too when it is decidable."""
    groups = SAMPLES[name]
    dist = two_level_distribution(groups)
    assert sum(dist.values()) == 1
    wide = [a for a in atoms(dist) if a[2] - a[1] >= 2 * MARGIN]
    low = sorted((a for a in wide if (a[1] + a[2]) / 2 < 0.45), key=lambda a: a[1] - a[2])[:2]
    high = sorted((a for a in wide if (a[1] + a[2]) / 2 > 0.55), key=lambda a: a[1] - a[2])[:2]
    levels = [1 - (a[1] + a[2]) for a in low] + [(a[1] + a[2]) - 1 for a in high]
    checked = 0
    for level in levels:
        r = bootstrap_rate([np.array(g, dtype=bool) for g in groups], n_boot=N_BOOT, seed=3, level=level)
        assert r.value == pytest.approx(np.mean([np.mean(g) for g in groups]), abs=1e-12)
        assert (r.n, r.seeds) == (sum(map(len, groups)), len(groups))
        for a, got in (((1 - level) / 2, r.low), ((1 + level) / 2, r.high)):
            want, margin = exact_quantile(dist, a)
            if margin < MARGIN:
                continue  # near an atom's edge: the sampled quantile may fall either side
            checked += 1
            assert got == pytest.approx(want, abs=1e-12), (name, level, a, got, want)
    assert checked >= 3, (name, levels)


def test_exact_oracle_by_hand():
    """The oracle itself on a case done by hand: one seed [0, 1] gives means 0, 1/2, 1 with 1/4, 1/2, 1/4;
    seeds [0, 0] and [1, 1] give 0, 1/2, 1 with 1/4, 1/2, 1/4 by the seed draw alone."""
    assert two_level_distribution([[0, 1]]) == {0: Fraction(1, 4), Fraction(1, 2): Fraction(1, 2), 1: Fraction(1, 4)}
    assert two_level_distribution([[0, 0], [1, 1]]) == {0: Fraction(1, 4), Fraction(1, 2): Fraction(1, 2),
                                                        1: Fraction(1, 4)}
