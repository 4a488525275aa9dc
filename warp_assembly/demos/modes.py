"""How many ways people push from the same situation: modes of ``f_h`` among neighbouring demonstrations.

The thesis motivates the mixture output, and explains why a one-component skill (k = 1, Fig. 5.4) cannot
assemble, by the ambiguity of the demonstrations: from one situation, different people push in different ways
(sections 3.2.4, 3.3.2). This module
measures that in a dataset. For each query frame it takes the ``neighbours`` other demonstrations that came
closest to the query's state — pose and twist ``(x, x_dot)``, each dimension in units of its spread over the
dataset — one frame from each, so that the sample holds independent people's choices rather than one
person's consecutive frames. Along each wrench axis their ``f_h`` (standardised the same way) is fitted
with one and with two Gaussians (scikit-learn). A neighbourhood counts as bimodal when, along some axis, two
components win by ``bic_margin`` in the Bayesian information criterion *and* separate: Ashman's D > 2
(``|mu_1 - mu_2| / sqrt((s_1^2 + s_2^2) / 2)``; D > 2 is where a two-Gaussian mixture has two peaks), with
neither component below ``min_weight``. The same test on a Gaussian surrogate of each neighbourhood (same
mean and covariance, same size) gives the test's false-positive rate, which the bimodal fraction is read
against.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture

from warp_assembly.demos.analysis import distance_to_goal
from warp_assembly.demos.dataset import DemoDataset

AXES = ("f_x", "f_y", "f_z", "t_x", "t_y", "t_z")


@dataclass(frozen=True)
class ForceModes:
    """Result of :func:`force_modes`.

    Attributes:
        queries: neighbourhoods tested; neighbours: demonstrations in each.
        bimodal_fraction: share of neighbourhoods whose ``f_h`` holds two separated modes.
        null_fraction: the same share on Gaussian surrogates (the test's false-positive rate).
        median_separation: median over the bimodal neighbourhoods of the largest Ashman's D (NaN if none).
        median_neighbour_distance: median distance of the farthest neighbour to its query, in the
            standardised state units (how local "the same situation" is).
        by_axis: ``{"f_x": share, ..., "t_z": share}`` of neighbourhoods bimodal along each wrench axis.
        by_distance: ``{"edges_mm": (K + 1,), "bimodal_fraction": (K,), "queries": (K,)}`` over the
            query's distance to the goal.
    """

    queries: int
    neighbours: int
    bimodal_fraction: float
    null_fraction: float
    median_separation: float
    median_neighbour_distance: float
    by_axis: dict
    by_distance: dict

    def to_dict(self) -> dict:
        return asdict(self)


def _state_and_wrench(ds: DemoDataset) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per demonstration: ``(T, 12)`` state (position, quaternion vector part, twist) and ``(T, 6)`` f_h."""
    states = [np.concatenate([d.x[:, :3], d.x[:, 4:7] * np.sign(d.x[:, 3:4] + 1e-12), d.x_dot], axis=1)
              for d in ds.demos]
    return states, [np.asarray(d.f_h, dtype=np.float64) for d in ds.demos]


def _padded(arrays: list[np.ndarray], fill: float) -> np.ndarray:
    out = np.full((len(arrays), max(len(a) for a in arrays), arrays[0].shape[1]), fill)
    for i, a in enumerate(arrays):
        out[i, :len(a)] = a
    return out


def neighbourhoods(ds: DemoDataset, queries: int, neighbours: int, seed: int = 0
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``f_h`` of the nearest other demonstrations around randomly drawn query frames.

    Returns ``f_h`` ``(Q, K, 6)`` standardised per axis over the dataset, the farthest neighbour's distance
    ``(Q,)`` in standardised state units and the query's distance to the goal ``(Q,)`` [m].
    """
    if queries < 1 or neighbours < 2:
        raise ValueError(f"need at least one query and two neighbours, got queries={queries}, neighbours={neighbours}")
    if len(ds.demos) <= neighbours:
        raise ValueError(f"{neighbours} neighbours need more than {neighbours} demonstrations, the dataset has "
                         f"{len(ds.demos)}")
    states, wrenches = _state_and_wrench(ds)
    all_states, all_f = np.concatenate(states), np.concatenate(wrenches)
    s_mean, s_std = all_states.mean(0), all_states.std(0) + 1e-12
    f_mean, f_std = all_f.mean(0), all_f.std(0) + 1e-12
    S = _padded([(s - s_mean) / s_std for s in states], 1e6)  # (D, L, 12); padding lies far from every state
    S_sq = (S ** 2).sum(-1)  # |s - q|^2 = |s|^2 - 2 s.q + |q|^2: one matrix-vector product per query
    F = _padded([(f - f_mean) / f_std for f in wrenches], 0.0)
    rng = np.random.default_rng(seed)
    lengths = np.array([len(s) for s in states])
    q_demo = rng.integers(0, len(states), queries)
    q_frame = (rng.random(queries) * lengths[q_demo]).astype(int)
    out_f = np.empty((queries, neighbours, 6))
    reach = np.empty(queries)
    for i, (d, t) in enumerate(zip(q_demo, q_frame)):
        q = S[d, t]
        dist = np.sqrt(np.maximum(S_sq - 2.0 * (S @ q) + q @ q, 0.0))  # (D, L)
        nearest = dist.argmin(1)  # each demonstration's closest frame
        closest = dist[np.arange(len(states)), nearest]
        closest[d] = np.inf  # not the query's own demonstration
        pick = np.argsort(closest)[:neighbours]
        out_f[i] = F[pick, nearest[pick]]
        reach[i] = closest[pick[-1]]
    goal = np.array([distance_to_goal(ds.demos[d].x[t:t + 1])[0] for d, t in zip(q_demo, q_frame)])
    return out_f, reach, goal


def two_modes(f: np.ndarray, bic_margin: float, min_weight: float, seed: int = 0) -> np.ndarray:
    """``(6,)`` Ashman's D of two separated modes along each axis of ``f`` ``(K, 6)``, 0 where one Gaussian does.

    Each wrench axis on its own (one against two 1-D Gaussians): a 6-D fit would pay 13 parameters in the BIC
    for a split that lives on one axis, and miss it in a neighbourhood of tens of demonstrations.
    """
    out = np.zeros(f.shape[1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        for axis in range(f.shape[1]):
            v = f[:, axis:axis + 1]
            one = GaussianMixture(1, reg_covar=1e-4, random_state=seed).fit(v)
            two = GaussianMixture(2, reg_covar=1e-4, n_init=2, random_state=seed).fit(v)
            if one.bic(v) - two.bic(v) <= bic_margin or two.weights_.min() < min_weight:
                continue
            mu, var = two.means_.ravel(), two.covariances_.ravel()
            d = abs(mu[0] - mu[1]) / np.sqrt((var[0] + var[1]) / 2)
            out[axis] = d if d > 2.0 else 0.0
    return out


def force_modes(ds: DemoDataset, queries: int = 400, neighbours: int = 40, bic_margin: float = 10.0,
                min_weight: float = 0.15, distance_edges_mm: tuple[float, ...] = (0.0, 5.0, 20.0, 1e9),
                seed: int = 0) -> ForceModes:
    """Share of situations in ``ds`` from which neighbouring demonstrations push in two separated ways.

    ``queries`` random frames, ``neighbours`` other demonstrations each (see the module docstring);
    ``distance_edges_mm`` bins the result by the query's distance to the goal [mm]. Seeded.
    """
    f, reach, goal = neighbourhoods(ds, queries, neighbours, seed)
    rng = np.random.default_rng(seed + 1)
    per_axis = np.array([two_modes(fi, bic_margin, min_weight, seed) for fi in f])  # (Q, 6)
    sep = per_axis.max(1)
    null = np.array([two_modes(rng.multivariate_normal(fi.mean(0), np.cov(fi.T), len(fi)), bic_margin, min_weight,
                               seed).max() for fi in f])
    edges = np.asarray(distance_edges_mm, dtype=np.float64)
    bins = np.clip(np.searchsorted(edges, goal * 1e3, side="right") - 1, 0, len(edges) - 2)
    counts = np.bincount(bins, minlength=len(edges) - 1)
    per_bin = [float((sep[bins == b] > 0).mean()) if counts[b] else float("nan") for b in range(len(edges) - 1)]
    return ForceModes(
        queries=int(queries), neighbours=int(neighbours), bimodal_fraction=float((sep > 0).mean()),
        null_fraction=float((null > 0).mean()),
        median_separation=float(np.median(sep[sep > 0])) if (sep > 0).any() else float("nan"),
        median_neighbour_distance=float(np.median(reach)),
        by_axis=dict(zip(AXES, (per_axis > 0).mean(0).tolist())),
        by_distance={"edges_mm": edges.tolist(), "bimodal_fraction": per_bin, "queries": counts.tolist()})
