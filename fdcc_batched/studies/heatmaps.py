"""Fig. 5.9: mean and standard deviation of the 6×6 Cartesian → Cartesian mappings over random configurations."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv, write_json

from ..mappings import mapping_label
from ..robot import load_robot
from .common import AXIS_LABELS, JacobianInertiaCache, build_mappings


def _default_mappings() -> list[dict]:
    return [{"name": "ji"}, {"name": "jt"}, {"name": "dls", "alpha": 0.1}, {"name": "fd", "gamma": 1.0},
            {"name": "fd", "gamma": 10.0}, {"name": "fd", "gamma": 100.0}, {"name": "fd", "gamma": 1000.0}]


@dataclass
class HeatmapConfig:
    """Attributes: robots; ``n_configs`` sampled uniformly in ``[-pi, pi]`` per joint; ``seed``; mapping entries."""

    robots: list[str] = field(default_factory=lambda: ["ur10", "lwa4p", "kr16_2"])
    n_configs: int = 100_000
    seed: int = 0
    mappings: list[dict] = field(default_factory=_default_mappings)


def mapping_statistics(cache: JacobianInertiaCache, mappings) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """Per mapping label: mean and standard deviation ``(6, 6)`` of ``J □`` over the cached configurations."""
    stats = {}
    for m in mappings:
        C = cache.cartesian_matrix(m)
        std, mean = torch.std_mean(C, dim=0)
        stats[mapping_label(m)] = (mean, std)
    return stats


def summarize(mean: torch.Tensor, std: torch.Tensor) -> dict[str, float]:
    """Scalar summaries of one mapping's heat maps (used for the thesis' claims)."""
    eye = torch.eye(6, dtype=mean.dtype)
    off = ~torch.eye(6, dtype=torch.bool)
    return {
        "max_abs_mean_minus_identity": float((mean - eye).abs().max()),
        "max_abs_offdiag_mean": float(mean[off].abs().max()),
        "mean_offdiag_std": float(std[off].mean()),
        "mean_diag_std": float(std.diagonal().mean()),
        "std_rx_ry": float(std[3, 4]),
        "std_offdiag_excluding_rx_ry": float(std[off & ~_rxry_mask()].mean()),
    }


def _rxry_mask() -> torch.Tensor:
    m = torch.zeros(6, 6, dtype=torch.bool)
    m[3, 4] = m[4, 3] = True
    return m


def plot_heatmaps(robot_name: str, stats: dict, path: Path) -> Path:
    """Two rows (mean, std) of 6×6 heat maps, one column per mapping, shared colour scale per row."""
    plt = pyplot()

    labels = list(stats)
    fig, axes = plt.subplots(2, len(labels), figsize=(2.3 * len(labels) + 1.0, 5.0), squeeze=False)
    vmax_mean = max(float(s[0].abs().max()) for s in stats.values())
    vmax_std = max(float(s[1].max()) for s in stats.values())
    for col, label in enumerate(labels):
        mean, std = stats[label]
        for row, (mat, kw) in enumerate([(mean, dict(cmap="RdBu_r", vmin=-vmax_mean, vmax=vmax_mean)),
                                         (std, dict(cmap="Reds", vmin=0.0, vmax=vmax_std))]):
            ax = axes[row, col]
            ax.imshow(mat.numpy(), **kw)
            ax.set_xticks(range(6), AXIS_LABELS, fontsize=7)
            ax.set_yticks(range(6), AXIS_LABELS, fontsize=7)
            if row == 0:
                ax.set_title(label, fontsize=9)
        if col == len(labels) - 1:
            fig.colorbar(axes[0, col].images[0], ax=axes[0, :].tolist(), shrink=0.8, label="mean")
            fig.colorbar(axes[1, col].images[0], ax=axes[1, :].tolist(), shrink=0.8, label="std")
    fig.suptitle(f"{robot_name}: J □ over random configurations (Fig. 5.9)")
    return save_figure(fig, path)


def run(cfg: HeatmapConfig, out_dir: Path) -> dict:
    """Run the study; writes ``heatmaps.csv``, ``heatmaps_<robot>.png`` and ``results.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    mappings = build_mappings(cfg.mappings)
    results, rows = {"study": "fig_5_9_heatmaps", "n_configs": cfg.n_configs, "robots": {}}, []
    for r_idx, name in enumerate(cfg.robots):
        robot = load_robot(name)
        gen = torch.Generator().manual_seed(cfg.seed + r_idx)
        t0 = time.perf_counter()
        q = robot.sample_configurations(cfg.n_configs, gen, -math.pi, math.pi)
        cache = JacobianInertiaCache(robot, q)
        stats = mapping_statistics(cache, mappings)
        compute_s = time.perf_counter() - t0
        for label, (mean, std) in stats.items():
            for stat_name, mat in (("mean", mean), ("std", std)):
                for i in range(6):
                    for j in range(6):
                        rows.append((name, label, stat_name, AXIS_LABELS[i], AXIS_LABELS[j], float(mat[i, j])))
        png = plot_heatmaps(name, stats, out_dir / f"heatmaps_{name}.png")
        results["robots"][name] = {
            "compute_seconds": compute_s,
            "png": png.name,
            "mappings": {label: summarize(mean, std) for label, (mean, std) in stats.items()},
        }
    write_csv(out_dir / "heatmaps.csv", ["robot", "mapping", "stat", "row", "col", "value"], rows)
    write_json(out_dir / "results.json", results)
    return results
