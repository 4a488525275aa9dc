"""Fig. 5.11: median condition number ``kappa = sigma_max / sigma_min`` (eq. 5.3) of the Cartesian → Cartesian
mappings over random configurations, against ``gamma`` for FD and ``alpha`` for DLS."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tqdm import tqdm

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv, write_json

from ..mappings import DampedLeastSquares, ForwardDynamics
from ..robot import load_robot
from .common import JacobianInertiaCache, extreme_singular_values


@dataclass
class ConditioningConfig:
    """Attributes: robots; ``n_configs`` uniform in ``[-pi, pi]``; ``seed``; the ``gammas`` and ``alphas`` grids;
    ``target_kappa`` — the level reported as "evades ill-conditioning"."""

    robots: list[str] = field(default_factory=lambda: ["ur10", "lwa4p", "kr16_2"])
    n_configs: int = 1000
    seed: int = 0
    gammas: list[float] = field(default_factory=lambda: [1, 2, 3, 5, 7.5, 10, 15, 20, 30, 50, 75, 100, 150, 200,
                                                         300, 500, 750, 1000])
    alphas: list[float] = field(default_factory=lambda: [1.0, 0.75, 0.5, 0.3, 0.2, 0.15, 0.1, 0.075, 0.05, 0.03,
                                                         0.02, 0.01, 0.005, 0.002, 0.001])
    target_kappa: float = 2.0


def median_without_outliers(x: torch.Tensor) -> tuple[float, int]:
    """Median of ``x`` ``(N,)`` after dropping Tukey outliers (outside ``[Q1 - 1.5 IQR, Q3 + 1.5 IQR]``).

    Returns the median and the number of samples dropped. Non-finite values count as outliers.
    """
    finite = x[torch.isfinite(x)]
    q1, q3 = torch.quantile(finite, 0.25), torch.quantile(finite, 0.75)
    iqr = q3 - q1
    keep = finite[(finite >= q1 - 1.5 * iqr) & (finite <= q3 + 1.5 * iqr)]
    return float(keep.median()), int(x.numel() - keep.numel())


def condition_numbers(cache: JacobianInertiaCache, mapping) -> torch.Tensor:
    """``kappa`` ``(B,)`` of ``J □`` (Fig. 5.8 b)."""
    smin, smax = extreme_singular_values(cache.cartesian_matrix(mapping))
    return smax / smin


def first_below(params: list[float], values: list[float], target: float) -> float | None:
    """The first parameter (in the given order) whose value is at or below ``target``; ``None`` if none is."""
    for p, v in zip(params, values):
        if v <= target:
            return p
    return None


def run(cfg: ConditioningConfig, out_dir: Path) -> dict:
    """Run the study; writes ``conditioning.csv``, ``conditioning.png`` and ``results.json``."""
    out_dir = Path(out_dir)
    results, rows, curves = {"study": "fig_5_11_conditioning", "n_configs": cfg.n_configs, "robots": {}}, [], {}
    for r_idx, name in enumerate(cfg.robots):
        robot = load_robot(name)
        q = robot.sample_configurations(cfg.n_configs, torch.Generator().manual_seed(cfg.seed + r_idx),
                                        -math.pi, math.pi)
        cache = JacobianInertiaCache(robot, q)
        fd, dls = [], []
        for g in tqdm(cfg.gammas, desc=f"{name} FD gamma", leave=False):
            med, dropped = median_without_outliers(condition_numbers(cache, ForwardDynamics(gamma=float(g))))
            fd.append(med)
            rows.append([name, "fd", "gamma", g, med, dropped])
        for a in tqdm(cfg.alphas, desc=f"{name} DLS alpha", leave=False):
            med, dropped = median_without_outliers(condition_numbers(cache, DampedLeastSquares(alpha=float(a))))
            dls.append(med)
            rows.append([name, "dls", "alpha", a, med, dropped])
        curves[name] = (fd, dls)
        results["robots"][name] = {
            "fd_median_kappa": dict(zip(map(str, cfg.gammas), fd)),
            "dls_median_kappa": dict(zip(map(str, cfg.alphas), dls)),
            "fd_first_gamma_below_target": first_below(cfg.gammas, fd, cfg.target_kappa),
            "dls_first_alpha_below_target": first_below(cfg.alphas, dls, cfg.target_kappa),
            "target_kappa": cfg.target_kappa,
        }
    png = plot_conditioning(cfg, curves, out_dir / "conditioning.png")
    results["png"] = png.name
    write_csv(out_dir / "conditioning.csv", ["robot", "mapping", "parameter", "value", "median_kappa",
                                             "outliers_dropped"], rows)
    write_json(out_dir / "results.json", results)
    return results


def plot_conditioning(cfg: ConditioningConfig, curves: dict, path: Path) -> Path:
    """Median kappa vs gamma (FD, left) and vs alpha (DLS, right; decreasing damping to the right)."""
    plt = pyplot()

    fig, (ax_fd, ax_dls) = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for name, (fd, dls) in curves.items():
        ax_fd.plot(cfg.gammas, fd, "o-", ms=3, label=name)
        ax_dls.plot(cfg.alphas, dls, "s-", ms=3, label=name)
    ax_fd.set_xscale("log")
    ax_fd.set_xlabel("end-effector dominance γ")
    ax_fd.set_ylabel("median κ of J □ (outliers excluded)")
    ax_fd.set_title("FD")
    ax_dls.set_xscale("log")
    ax_dls.invert_xaxis()
    ax_dls.set_xlabel("damping α (decreasing →)")
    ax_dls.set_title("DLS")
    for ax in (ax_fd, ax_dls):
        ax.axhline(cfg.target_kappa, color="k", ls=":", lw=0.8)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Ill-conditioning of FD and DLS (Fig. 5.11)")
    return save_figure(fig, path)
