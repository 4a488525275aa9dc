"""Figures of a demonstration dataset (thesis Fig. 3.8a, 3.9-3.12, 5.1, 5.2) and the report that draws them all.

:func:`dataset_report` is what ``scripts/analyze_dataset.py`` runs: it bins the frames
(:mod:`warp_assembly.demos.analysis`), tests the ambiguity of ``f_h`` (:mod:`warp_assembly.demos.modes`),
draws the eight figures into a folder and returns the summary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from assembly_common.plotting import pyplot, save_figure
from warp_assembly.demos import analysis
from warp_assembly.demos.analysis import BinnedStats, Frames
from warp_assembly.demos.dataset import DemoDataset
from warp_assembly.demos.modes import ForceModes, force_modes

MM = 1e3
F_NAMES = ["f_x [N]", "f_y [N]", "f_z [N]", "t_x [N m]", "t_y [N m]", "t_z [N m]"]
V_NAMES = ["x_dot [m/s]", "y_dot [m/s]", "z_dot [m/s]", "w_x [rad/s]", "w_y [rad/s]", "w_z [rad/s]"]


def plot_xyz_traces(ds: DemoDataset, n_max: int, path: Path) -> None:
    """Fig. 3.8a: the xyz traces (mm) of the first ``n_max`` demonstrations, goal at the origin."""
    plt = pyplot()
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    for d in ds.demos[:n_max]:
        ax.plot(*(d.x[:, :3] * MM).T, lw=0.6)
    ax.scatter([0], [0], [0], c="k", marker="x", s=40)
    ax.set(xlabel="x [mm]", ylabel="y [mm]", zlabel="z [mm]", title=f"xyz traces of {min(n_max, len(ds.demos))} demonstrations")
    save_figure(fig, path, dpi=120, tight=False)


def plot_band(stats: BinnedStats, overlay: tuple[np.ndarray, np.ndarray], label: str, path: Path) -> None:
    """Fig. 3.9: min/mean/max of f_h binned over the distance to the goal, one demonstration ``overlay`` on top."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True)
    c = stats.centers * MM
    for j, ax in enumerate(axes.flat):
        ax.fill_between(c, stats.min[:, j], stats.max[:, j], color="tab:blue", alpha=0.25, label="min / max")
        ax.plot(c, stats.mean[:, j], color="tab:blue", lw=1.2, label="mean")
        ax.plot(overlay[0] * MM, overlay[1][:, j], color="tab:red", lw=0.7, label=label)
        ax.set(ylabel=F_NAMES[j])
    for ax in axes[1]:
        ax.set_xlabel("distance to goal [mm]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("f_h along the insertion (binned over all demonstrations)")
    fig.tight_layout()
    save_figure(fig, path, dpi=120, tight=False)


def plot_variance(stats: BinnedStats, path: Path) -> None:
    """Fig. 3.10: the variance of each f_h component per distance bin."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True)
    for j, ax in enumerate(axes.flat):
        ax.plot(stats.centers * MM, stats.var[:, j], marker=".", lw=1)
        ax.set(ylabel=f"var {F_NAMES[j]}^2")
    for ax in axes[1]:
        ax.set_xlabel("distance to goal [mm]")
    fig.suptitle(f"variance of f_h in {len(stats.centers)} bins")
    fig.tight_layout()
    save_figure(fig, path, dpi=120, tight=False)


def plot_histograms(frames: Frames, edges: np.ndarray, value_bins: int, band: BinnedStats, path: Path) -> None:
    """Fig. 3.11: 2-D histograms (log count) of f_h and x_dot over the distance to the goal."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 3, figsize=(13, 12), sharex=True)
    for block, (values, names) in enumerate(((frames.f_h, F_NAMES), (frames.x_dot, V_NAMES))):
        counts, vedges = analysis.histogram2d(frames.distance, values, edges, value_bins)
        for j in range(6):
            ax = axes.flat[6 * block + j]
            ax.pcolormesh(edges * MM, vedges[j], np.log1p(counts[j].T), cmap="Greys", shading="flat")
            if block == 0:
                ax.plot(band.centers * MM, band.min[:, j], "tab:blue", lw=0.6)
                ax.plot(band.centers * MM, band.max[:, j], "tab:blue", lw=0.6)
            ax.set(ylabel=names[j])
    for ax in axes[-1]:
        ax.set_xlabel("distance to goal [mm]")
    fig.suptitle("2-D histograms of f_h and x_dot (log count)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110, tight=False)


def plot_over_time(ds: DemoDataset, idx: list[int], exact: bool, path: Path) -> None:
    """Fig. 3.12: x, z, q_z, w_z, f_z, t_z over time of the demonstrations ``idx`` (same or nearest starts)."""
    plt = pyplot()
    panels = [("x [mm]", lambda d: d.x[:, 0] * MM), ("z [mm]", lambda d: d.x[:, 2] * MM), ("q_z", lambda d: d.x[:, 6]),
              ("w_z [rad/s]", lambda d: d.x_dot[:, 5]), ("f_z [N]", lambda d: d.f_h[:, 2]), ("t_z [N m]", lambda d: d.f_h[:, 5])]  # fmt: skip
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 11), sharex=True)
    for i in idx:
        d = ds.demos[i]
        for ax, (_, fn) in zip(axes, panels):
            ax.plot(d.t, fn(d), lw=0.8, label=f"{ds.keys[i]} ({d.meta['duration_s']:.1f} s)")
    for ax, (name, _) in zip(axes, panels):
        ax.set_ylabel(name)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("t [s]")
    start = np.round(np.asarray(ds.demos[idx[0]].meta["start_pose"][:3]) * MM, 1).tolist()
    fig.suptitle(f"{len(idx)} demonstrations from {'the same start' if exact else 'the closest starts to'} {start} mm")
    fig.tight_layout()
    save_figure(fig, path, dpi=110, tight=False)


def plot_durations(ds: DemoDataset, q: list[float], path: Path) -> None:
    """Fig. 5.1: histogram of the demonstrations' durations (train/valid stacked) with the quartiles ``q``."""
    plt = pyplot()
    dur = ds.durations()
    fig, ax = plt.subplots(figsize=(8, 4))
    groups = [(name, [ds.keys.index(k) for k in ds.masks.get(name, []) if k in ds.keys]) for name in ("train", "valid")]
    groups = [(n, g) for n, g in groups if g] or [("all", list(range(len(ds.demos))))]
    bins = np.histogram_bin_edges(dur, bins=min(50, max(5, len(dur) // 5)))
    ax.hist([dur[g] for _, g in groups], bins=bins, stacked=True, label=[f"{n} ({len(g)})" for n, g in groups])
    for i, v in enumerate(q):
        ax.axvline(v, color="k", ls="--", lw=1)
        ax.text(v, ax.get_ylim()[1] * 0.95, f" Q{i + 1} = {v:.1f} s", fontsize=8)
    ax.set(xlabel="duration [s]", ylabel="demonstrations", title=f"{len(dur)} demonstrations, {dur.sum() / 60:.1f} min in all")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=120, tight=False)


def plot_by_order(ds: DemoDataset, window: int, path: Path) -> None:
    """Fig. 5.2: duration over the order of creation with a running mean of ``window`` demonstrations."""
    plt = pyplot()
    order = analysis.creation_order(ds)
    dur = ds.durations()[np.argsort(order)]
    order = np.sort(order)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.scatter(order, dur, s=6, alpha=0.6, label="demonstration")
    ax.plot(order, analysis.running_mean(dur, window), color="tab:red", label=f"running mean ({window})")
    ax.set(xlabel="order of creation", ylabel="duration [s]", title="duration over order of creation")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=120, tight=False)


def plot_force_modes(modes: ForceModes, path: Path) -> None:
    """Share of situations whose neighbouring demonstrations push in two separated ways: by the query's
    distance to the goal (left) and by wrench axis (right), against the test's false-positive rate."""
    plt = pyplot()
    fig, (by_d, by_a) = plt.subplots(1, 2, figsize=(10, 3.6), gridspec_kw={"width_ratios": [3, 4]})
    edges = modes.by_distance["edges_mm"]
    labels = [f"{a:g}-{b:g} mm" if b < 1e6 else f"> {a:g} mm" for a, b in zip(edges[:-1], edges[1:])]
    by_d.bar(labels, [100 * v for v in modes.by_distance["bimodal_fraction"]], color="tab:blue")
    for i, n in enumerate(modes.by_distance["queries"]):
        by_d.annotate(f"n={n}", (i, 0), xytext=(0, 3), textcoords="offset points", ha="center", fontsize=8, color="w")
    by_d.set(xlabel="query's distance to the goal", ylabel="two separated f_h modes [%]",
             title=f"{modes.neighbours} nearest other demonstrations each")
    by_a.bar(list(modes.by_axis), [100 * v for v in modes.by_axis.values()], color="tab:green")
    by_a.set(xlabel="wrench axis", title="along which axis")
    for ax in (by_d, by_a):
        ax.axhline(100 * modes.bimodal_fraction, color="tab:blue", ls="--", lw=1, label="any axis, all situations")
        ax.axhline(100 * modes.null_fraction, color="k", ls=":", label="Gaussian surrogate (false positives)")
    by_a.legend(fontsize=8)
    save_figure(fig, path, dpi=110)


def dataset_report(ds: DemoDataset, out_dir: Path, max_distance: float = 0.04, band_bins: int = 180,
                   variance_bins: int = 40, value_bins: int = 60, overlay_demo: int = 0, same_start: int = 5,
                   max_traces: int = 100, trend_window: int = 25, modes_queries: int = 400,
                   modes_neighbours: int = 40) -> dict:
    """Draw the eight figures of ``ds`` into ``out_dir`` and return :func:`analysis.summary` plus what they show.

    ``max_distance`` (m) truncates the binned figures at that distance to the goal; ``band_bins``,
    ``variance_bins``, ``value_bins`` are the bin counts of Fig. 3.9/3.11, 3.10 and the 2-D histograms'
    ordinate; ``overlay_demo`` is drawn over the band; ``same_start`` demonstrations from the same (or the
    nearest) start go over time; ``max_traces`` xyz traces; ``trend_window`` demonstrations per running mean;
    ``modes_queries`` situations with ``modes_neighbours`` demonstrations each test the ambiguity of
    ``f_h`` (:func:`~warp_assembly.demos.modes.force_modes`; skipped, with ``force_modes: null`` and the
    reason in ``force_modes_skipped``, when ``modes_queries`` is 0 or the dataset has too few demonstrations).
    """
    out_dir = Path(out_dir)
    frames = analysis.stack_frames(ds)
    band_edges = np.linspace(0.0, max_distance, band_bins + 1)
    band = analysis.binned_stats(frames.distance, frames.f_h, band_edges)
    var = analysis.binned_stats(frames.distance, frames.f_h, np.linspace(0.0, max_distance, variance_bins + 1))
    k = int(overlay_demo)
    if not 0 <= k < len(ds.demos):
        raise ValueError(f"overlay_demo must index one of the {len(ds.demos)} demonstrations, got {k}")
    overlay = (analysis.distance_to_goal(ds.demos[k].x), ds.demos[k].f_h)
    group = analysis.group_by_start_pose(ds)[0]
    exact = len(group) >= 2
    same = group[:same_start] if exact else analysis.nearest_start_poses(ds, same_start)

    plot_xyz_traces(ds, max_traces, out_dir / "xyz_traces.png")
    plot_band(band, overlay, ds.keys[k], out_dir / "f_h_band.png")
    plot_variance(var, out_dir / "f_h_variance.png")
    plot_histograms(frames, band_edges, value_bins, band, out_dir / "histograms.png")
    plot_over_time(ds, same, exact, out_dir / "features_over_time.png")
    results = analysis.summary(ds)
    plot_durations(ds, results["duration_quartiles_s"], out_dir / "durations.png")
    plot_by_order(ds, trend_window, out_dir / "durations_by_order.png")
    # too few demonstrations for the neighbourhoods is not an error of the other figures: say so in the results
    modes = force_modes(ds, modes_queries, modes_neighbours) if 0 < modes_neighbours < len(ds.demos) and modes_queries \
        else None
    if modes is not None:
        plot_force_modes(modes, out_dir / "force_modes.png")
    results.update({
        "force_modes": None if modes is None else modes.to_dict(),
        "force_modes_skipped": None if modes is not None else (
            "modes_queries = 0" if not modes_queries else
            f"{len(ds.demos)} demonstrations, modes_neighbours = {modes_neighbours} needs more"),
        "frames_within_max_distance": int(band.count.sum()), "same_start_demos": [ds.keys[i] for i in same],
        "same_start_exact": exact, "figures": sorted(p.name for p in out_dir.glob("*.png")),
    })  # fmt: skip
    return results
