"""Statistics of a demonstration dataset (thesis section 3.2.4, Fig. 3.8-3.12, 5.1, 5.2).

The distance to the goal ``||x[:3]||`` serves as the one-dimensional reference along the insertion;
frames of all demonstrations are grouped into bins of it ("statistical data binning", Fig. 3.9) to
expose the spread (min/max band), the variance (Fig. 3.10) and the density (Fig. 3.11) of ``f_h`` and
``x_dot``. Pure functions over numpy arrays and a :class:`~warp_assembly.demos.dataset.DemoDataset`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import bootstrap, spearmanr

from warp_assembly.demos.dataset import QUALITY_MASKS, DemoDataset, duration_quartiles


@dataclass
class Frames:
    """All frames of a dataset stacked: ``N`` = total number of frames.

    Attributes:
        distance: ``(N,)`` distance of A's origin to the goal [m].
        f_h: ``(N, 6)`` wrench [N, N m]; x_dot: ``(N, 6)`` twist [m/s, rad/s].
        demo: ``(N,)`` index of each frame's demonstration in ``DemoDataset.demos``.
    """

    distance: np.ndarray
    f_h: np.ndarray
    x_dot: np.ndarray
    demo: np.ndarray


@dataclass
class BinnedStats:
    """Per-bin statistics of ``D`` features over ``K`` distance bins (NaN where a bin is empty).

    Attributes:
        edges: ``(K + 1,)`` bin edges [m]; centers: ``(K,)``; count: ``(K,)`` frames per bin.
        min, max, mean, var: ``(K, D)``; ``var`` is the maximum-likelihood variance of a normal
            distribution fitted to the bin (Fig. 3.10).
    """

    edges: np.ndarray
    centers: np.ndarray
    count: np.ndarray
    min: np.ndarray
    max: np.ndarray
    mean: np.ndarray
    var: np.ndarray


def distance_to_goal(x: np.ndarray) -> np.ndarray:
    """``(T,)`` distance ``||x[:, :3]||`` of A's origin to the goal for poses ``x`` ``(T, 7)`` [m]."""
    x = np.asarray(x)
    if x.ndim != 2 or x.shape[1] != 7:
        raise ValueError(f"expected poses of shape (T, 7), got {x.shape}")
    return np.linalg.norm(x[:, :3], axis=1)


def stack_frames(ds: DemoDataset) -> Frames:
    """Concatenate the frames of every demonstration of ``ds``."""
    if not ds.demos:
        raise ValueError("the dataset holds no demonstrations")
    return Frames(
        distance=np.concatenate([distance_to_goal(d.x) for d in ds.demos]),
        f_h=np.concatenate([d.f_h for d in ds.demos]).astype(np.float64),
        x_dot=np.concatenate([d.x_dot for d in ds.demos]).astype(np.float64),
        demo=np.concatenate([np.full(d.num_samples, i) for i, d in enumerate(ds.demos)]),
    )


def bin_index(distance: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """``(N,)`` bin of each distance for ``edges`` ``(K + 1,)``: ``edges[k] <= d < edges[k+1]`` -> ``k``
    (the last bin includes its right edge); ``-1`` outside ``[edges[0], edges[-1]]``."""
    edges = np.asarray(edges, dtype=np.float64)
    if edges.ndim != 1 or edges.size < 2 or not np.all(np.diff(edges) > 0):
        raise ValueError(f"expected increasing bin edges (K + 1,), got {edges}")
    k = np.searchsorted(edges, distance, side="right") - 1
    k[distance == edges[-1]] = edges.size - 2
    k[(distance < edges[0]) | (distance > edges[-1])] = -1
    return k


def binned_stats(distance: np.ndarray, values: np.ndarray, edges: np.ndarray) -> BinnedStats:
    """Min, max, mean and variance of ``values`` ``(N, D)`` in distance bins ``edges`` ``(K + 1,)``.

    Frames outside the edges are ignored (the thesis truncates beyond 40 mm, where motion is free).
    """
    values = np.asarray(values, dtype=np.float64)
    distance = np.asarray(distance, dtype=np.float64)
    if values.ndim != 2 or values.shape[0] != distance.shape[0]:
        raise ValueError(f"expected values (N, D) matching distance (N,) = {distance.shape}, got {values.shape}")
    edges = np.asarray(edges, dtype=np.float64)
    k = bin_index(distance, edges)
    keep = k >= 0
    k, v = k[keep], values[keep]
    n_bins, dims = edges.size - 1, values.shape[1]
    count = np.bincount(k, minlength=n_bins)
    total = np.zeros((n_bins, dims))
    np.add.at(total, k, v)
    lo = np.full((n_bins, dims), np.inf)
    hi = np.full((n_bins, dims), -np.inf)
    np.minimum.at(lo, k, v)
    np.maximum.at(hi, k, v)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count[:, None]
        sq = np.zeros((n_bins, dims))
        np.add.at(sq, k, (v - mean[k]) ** 2)  # two-pass: no cancellation for large offsets
        var = sq / count[:, None]
    empty = count == 0
    for a in (lo, hi, mean, var):
        a[empty] = np.nan
    return BinnedStats(edges, 0.5 * (edges[1:] + edges[:-1]), count, lo, hi, mean, var)


def histogram2d(
    distance: np.ndarray, values: np.ndarray, distance_edges: np.ndarray, n_value_bins: int = 60
) -> tuple[np.ndarray, np.ndarray]:
    """Per-feature 2-D histograms of ``values`` ``(N, D)`` over distance (Fig. 3.11's 180 x 60 grid).

    Returns:
        ``counts`` ``(D, K, M)`` frames per (distance bin, value bin) and ``value_edges`` ``(D, M + 1)``
        spanning each feature's range among the frames inside the distance edges.
    """
    values = np.asarray(values, dtype=np.float64)
    k = bin_index(np.asarray(distance, dtype=np.float64), distance_edges)
    keep = k >= 0
    k, v = k[keep], values[keep]
    n_bins = len(distance_edges) - 1
    counts = np.zeros((values.shape[1], n_bins, n_value_bins), dtype=np.int64)
    value_edges = np.zeros((values.shape[1], n_value_bins + 1))
    for j in range(values.shape[1]):  # D = 6 features, not a per-frame loop
        lo, hi = (v[:, j].min(), v[:, j].max()) if len(v) else (0.0, 1.0)
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
        value_edges[j] = np.linspace(lo, hi, n_value_bins + 1)
        m = np.clip(np.searchsorted(value_edges[j], v[:, j], side="right") - 1, 0, n_value_bins - 1)
        np.add.at(counts[j], (k, m), 1)
    return counts, value_edges


def group_by_start_pose(ds: DemoDataset, atol: float = 1e-6) -> list[list[int]]:
    """Indices of demonstrations whose start poses agree within ``atol``, largest group first."""
    poses = np.stack([np.asarray(d.meta["start_pose"], dtype=np.float64) for d in ds.demos])
    groups: list[list[int]] = []
    assigned = np.zeros(len(poses), dtype=bool)
    for i in range(len(poses)):
        if assigned[i]:
            continue
        same = np.all(np.abs(poses - poses[i]) <= atol, axis=1) & ~assigned
        assigned |= same
        groups.append(np.flatnonzero(same).tolist())
    return sorted(groups, key=len, reverse=True)


def nearest_start_poses(ds: DemoDataset, n: int) -> list[int]:
    """The demonstration with the most common start pose and the ``n - 1`` with the closest starts
    (position distance), for Fig. 3.12 when no start pose repeats exactly."""
    group = group_by_start_pose(ds)[0]
    poses = np.stack([np.asarray(d.meta["start_pose"])[:3] for d in ds.demos])
    order = np.argsort(np.linalg.norm(poses - poses[group[0]], axis=1), kind="stable")
    return order[:n].tolist()


def duration_trend(durations: np.ndarray, order: np.ndarray, n_boot: int = 2000, seed: int = 0) -> dict:
    """Trend of duration over order of creation (Fig. 5.2): the least-squares slope [s per demo], the mean
    duration of the first and the last quarter of demonstrations [s], and Spearman's ρ with its 95 % bootstrap
    interval over demonstrations (``n_boot`` resamples from ``seed``; ``None`` for fewer than 3 demos)."""
    durations = np.asarray(durations, dtype=np.float64)
    order = np.asarray(order, dtype=np.float64)
    if durations.shape != order.shape or durations.size < 2:
        raise ValueError(f"expected matching (N,) durations and order with N >= 2, got {durations.shape}, {order.shape}")
    by_order = durations[np.argsort(order, kind="stable")]
    q = max(1, len(by_order) // 4)
    slope = float(np.polyfit(order, durations, 1)[0]) if np.ptp(order) > 0 else 0.0
    rho = ci = None
    if durations.size >= 3 and np.ptp(order) > 0 and np.ptp(durations) > 0:
        rho = float(spearmanr(order, durations).statistic)
        boot = bootstrap((order, durations), lambda o, d: spearmanr(o, d).statistic, paired=True, vectorized=False,
                         n_resamples=n_boot, method="percentile", confidence_level=0.95, rng=np.random.default_rng(seed))
        ci = [float(boot.confidence_interval.low), float(boot.confidence_interval.high)]
    return {"slope_s_per_demo": slope, "first_quarter_mean_s": float(by_order[:q].mean()),
            "last_quarter_mean_s": float(by_order[-q:].mean()), "spearman_rho": rho, "spearman_rho_ci": ci}  # fmt: skip


def creation_order(ds: DemoDataset) -> np.ndarray:
    """``(N,)`` order in which the demonstrations were *started* (Fig. 5.2's axis).

    Batched recorders finish fast trials first, so the write order (``meta["order"]``) sorts by
    completion and makes durations seem to grow over a session; the trial index they store
    (``meta["trial"]``) is used when every demo has one.
    """
    trials = [d.meta.get("trial") for d in ds.demos]
    if all(t is not None for t in trials):
        return np.asarray(trials, dtype=np.int64)
    return np.asarray([d.meta["order"] for d in ds.demos], dtype=np.int64)


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """``(N,)`` mean over the trailing ``window`` values (fewer at the start)."""
    values = np.asarray(values, dtype=np.float64)
    c = np.concatenate([[0.0], np.cumsum(values)])
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(0, idx - window)
    return (c[idx] - c[lo]) / (idx - lo)


def summary(ds: DemoDataset) -> dict:
    """Counts, durations and quartiles of a dataset (Fig. 5.1's caption figures)."""
    durations = ds.durations()
    frames = np.array([d.num_samples for d in ds.demos])
    q = duration_quartiles(durations)
    dts = np.concatenate([np.diff(d.t) for d in ds.demos if d.num_samples > 1] or [np.array([np.nan])])
    out = {
        "task": ds.env_args["env_name"],
        "demos": len(ds.demos),
        "successful": int(sum(bool(d.meta["success"]) for d in ds.demos)),
        "frames": int(frames.sum()),
        "frame_rate_hz": float(1.0 / np.median(dts)) if np.isfinite(dts).any() else None,
        "total_duration_s": float(durations.sum()),
        "duration_s": {"min": float(durations.min()), "mean": float(durations.mean()),
                       "median": float(np.median(durations)), "max": float(durations.max())},
        "duration_quartiles_s": [float(v) for v in q],
        "masks": {name: len(keys) for name, keys in sorted(ds.masks.items())},
    }  # fmt: skip
    if len(ds.demos) >= 2:
        out["duration_trend"] = duration_trend(durations, creation_order(ds))
    missing = [m for m in QUALITY_MASKS if m not in ds.masks]
    if missing:
        out["missing_masks"] = missing
    return out
