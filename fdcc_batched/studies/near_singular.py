"""Fig. 5.12 / 5.13: relative manipulability ``sigma_min(□) / sigma_min(J^-1)`` (eq. 5.4) and relative
instability ``sigma_max(□) / sigma_max(J^T)`` (eq. 5.5) of the Cartesian → joint mappings, averaged over
near-singular configurations found by a batched particle swarm minimising ``|det J|``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tqdm import tqdm

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv, write_json

from ..fused import FusedFD
from ..mappings import DampedLeastSquares, ForwardDynamics, JacobianInverse, JacobianTranspose
from .pso import PSOConfig, particle_swarm_minimize
from ..robot import Robot, load_robot
from ..virtual_model import VirtualModel
from .common import JacobianInertiaCache, det_manipulability, extreme_singular_values


@dataclass
class NearSingularConfig:
    """Attributes: robots; ``n_configs`` near-singular configurations (one PSO swarm each); ``seed``;
    ``det_fraction`` — "near-singular" means ``|det J|`` at most this fraction of its median over random
    configurations (the swarm stops improving there, so the configurations are close to, not exactly at, a
    singularity); PSO ``n_particles`` and ``iterations``; the ``gammas`` and ``alphas`` grids."""

    robots: list[str] = field(default_factory=lambda: ["ur10", "lwa4p", "kr16_2"])
    n_configs: int = 1000
    seed: int = 0
    det_fraction: float = 1e-3
    n_particles: int = 24
    iterations: int = 120
    gammas: list[float] = field(default_factory=lambda: [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000,
                                                         1e4, 1e5, 1e6])
    alphas: list[float] = field(default_factory=lambda: [1.0, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002,
                                                         0.001, 0.0005, 0.0002, 0.0001])


def find_near_singular(robot: Robot, n_configs: int, generator: torch.Generator, pso: PSOConfig,
                       det_threshold: float = 0.0, low: float = -math.pi, high: float = math.pi,
                       progress: bool = False):
    """``n_configs`` configurations ``(n_configs, n)`` of small Yoshikawa manipulability, one PSO swarm each.

    The objective is ``max(|det J|, det_threshold)``: a swarm keeps the first position at or below the
    threshold (``0`` minimises all the way to a singularity).

    Returns the configurations and their manipulability ``(n_configs,)``.
    """
    fused = FusedFD(robot, VirtualModel(1.0))

    def manipulability(q: torch.Tensor) -> torch.Tensor:
        return det_manipulability(fused.kinematics_and_inertia(q.contiguous())[1])

    def objective(q: torch.Tensor) -> torch.Tensor:
        return manipulability(q).clamp(min=det_threshold)

    kw = dict(dtype=robot.dtype, device=robot.device)
    res = particle_swarm_minimize(objective, n_configs, torch.full((robot.dof,), low, **kw),
                                  torch.full((robot.dof,), high, **kw), generator, pso, progress=progress)
    return res.best_x, manipulability(res.best_x)


def relative_measures(cache: JacobianInertiaCache, mapping, ref_min: torch.Tensor, ref_max: torch.Tensor):
    """Per configuration: relative manipulability and relative instability ``(B,)`` of ``mapping``."""
    smin, smax = extreme_singular_values(cache.joint_matrix(mapping))
    return smin / ref_min, smax / ref_max


def run(cfg: NearSingularConfig, out_dir: Path) -> dict:
    """Run the study; writes ``near_singular.csv``, ``near_singular_configs_<robot>.csv``,
    ``relative_manipulability.png``, ``relative_instability.png``, ``tradeoff.png`` and ``results.json``."""
    out_dir = Path(out_dir)
    results, rows, curves = {"study": "fig_5_12_5_13_near_singular", "n_configs": cfg.n_configs, "robots": {}}, [], {}
    pso = PSOConfig(n_particles=cfg.n_particles, iterations=cfg.iterations, periodic=True)
    for r_idx, name in enumerate(cfg.robots):
        robot = load_robot(name)
        gen = torch.Generator().manual_seed(cfg.seed + r_idx)
        q_rand = robot.sample_configurations(10_000, gen)
        threshold = cfg.det_fraction * float(det_manipulability(robot.jacobian(q_rand)).median())
        q, manip = find_near_singular(robot, cfg.n_configs, gen, pso, det_threshold=threshold, progress=True)
        cache = JacobianInertiaCache(robot, q)
        ref_min = extreme_singular_values(cache.joint_matrix(JacobianInverse()))[0]
        ref_max = extreme_singular_values(cache.joint_matrix(JacobianTranspose()))[1]
        fd = [relative_measures(cache, ForwardDynamics(gamma=float(g)), ref_min, ref_max)
              for g in tqdm(cfg.gammas, desc=f"{name} FD", leave=False)]
        dls = [relative_measures(cache, DampedLeastSquares(alpha=float(a)), ref_min, ref_max)
               for a in tqdm(cfg.alphas, desc=f"{name} DLS", leave=False)]
        summary = {}
        for method, params, values in (("fd", cfg.gammas, fd), ("dls", cfg.alphas, dls)):
            for p, (rm, ri) in zip(params, values):
                entry = [float(rm.mean()), float(ri.mean()), float(rm.median()), float(ri.median())]
                rows.append([name, method, p] + entry)
                summary.setdefault(method, {})[str(p)] = dict(zip(
                    ["rel_manipulability_mean", "rel_instability_mean", "rel_manipulability_median",
                     "rel_instability_median"], entry))
        curves[name] = (fd, dls)
        write_csv(out_dir / f"near_singular_configs_{name}.csv", [f"q{i + 1}" for i in range(robot.dof)] + ["manip"],
                  [list(map(float, q[b])) + [float(manip[b])] for b in range(q.shape[0])])
        results["robots"][name] = {
            "det_threshold": threshold,
            "fraction_below_threshold": float((manip <= threshold).double().mean()),
            "manipulability_of_found_configs": {"median": float(manip.median()), "max": float(manip.max()),
                                                "min": float(manip.min())},
            **summary,
        }
    results["png"] = [p.name for p in plot_all(cfg, curves, out_dir)]
    write_csv(out_dir / "near_singular.csv", ["robot", "mapping", "parameter", "rel_manipulability_mean",
                                              "rel_instability_mean", "rel_manipulability_median",
                                              "rel_instability_median"], rows)
    write_json(out_dir / "results.json", results)
    return results


def plot_all(cfg: NearSingularConfig, curves: dict, out_dir: Path) -> list[Path]:
    """Fig. 5.12 (relative manipulability), Fig. 5.13 (relative instability) and the trade-off of both."""
    plt = pyplot()

    paths = []
    for idx, (fname, ylabel, title) in enumerate([
        ("relative_manipulability.png", "mean σ_min(□) / σ_min(J⁻¹)", "Relative manipulability (Fig. 5.12)"),
        ("relative_instability.png", "mean σ_max(□) / σ_max(Jᵀ)", "Relative instability (Fig. 5.13)"),
    ]):
        fig, (ax_fd, ax_dls) = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        for name, (fd, dls) in curves.items():
            ax_fd.plot(cfg.gammas, [float(v[idx].mean()) for v in fd], "o-", ms=3, label=name)
            ax_dls.plot(cfg.alphas, [float(v[idx].mean()) for v in dls], "s-", ms=3, label=name)
        ax_fd.set_xscale("log")
        ax_fd.set_xlabel("end-effector dominance γ")
        ax_fd.set_title("FD")
        ax_fd.set_ylabel(ylabel)
        ax_dls.set_xscale("log")
        ax_dls.invert_xaxis()
        ax_dls.set_xlabel("damping α (decreasing →)")
        ax_dls.set_title("DLS")
        for ax in (ax_fd, ax_dls):
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"{title}, {cfg.n_configs} near-singular configurations")
        paths.append(save_figure(fig, out_dir / fname))
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for c_idx, (name, (fd, dls)) in enumerate(curves.items()):
        color = f"C{c_idx}"
        ax.plot([float(v[0].mean()) for v in fd], [float(v[1].mean()) for v in fd], "o-", ms=3, color=color,
                label=f"{name} FD (γ)")
        ax.plot([float(v[0].mean()) for v in dls], [float(v[1].mean()) for v in dls], "s--", ms=3, color=color,
                label=f"{name} DLS (α)")
    ax.set_xlabel("relative manipulability")
    ax.set_ylabel("relative instability")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Manipulability vs instability near singularities")
    paths.append(save_figure(fig, out_dir / "tradeoff.png"))
    return paths
