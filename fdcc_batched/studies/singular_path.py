"""Fig. 5.10 / 2.5: sigma_min and sigma_max of the Cartesian → joint mappings along a joint-space line
between two singular configurations."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import torch

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv, write_json

from ..mappings import mapping_label
from ..robot import Robot, load_robot
from .common import JacobianInertiaCache, build_mappings, det_manipulability, extreme_singular_values


def _default_endpoints() -> dict:
    # seeds near an elbow singularity (start) and a wrist singularity (end); `refine_singular` snaps the
    # named joint onto the exact singularity
    return {
        "ur10": {"q_a": [0.3, -1.2, 0.0, -1.0, 1.2, 0.4], "joint_a": 2,
                 "q_b": [1.0, -0.8, 1.5, -1.3, 0.0, -0.6], "joint_b": 4},
        "lwa4p": {"q_a": [0.3, 0.6, 0.0, 0.5, 1.0, 0.4], "joint_a": 2,
                  "q_b": [1.0, 0.9, 1.2, -0.6, 0.0, -0.6], "joint_b": 4},
        "kr16_2": {"q_a": [0.3, -1.2, -0.05, 0.5, 1.0, 0.4], "joint_a": 2,
                   "q_b": [1.0, -0.6, 0.8, -0.6, 0.0, -0.6], "joint_b": 4},
    }


def _default_mappings() -> list[dict]:
    return [{"name": "ji"}, {"name": "jt"}, {"name": "dls", "alpha": 0.1}, {"name": "fd", "gamma": 1.0},
            {"name": "fd", "gamma": 10.0}, {"name": "fd", "gamma": 100.0}, {"name": "fd", "gamma": 1000.0}]


@dataclass
class SingularPathConfig:
    """Attributes: robots; ``endpoints`` per robot (seed configurations and the joint to refine); ``steps``
    along the path; ``overshoot`` — fraction of the path added beyond each singular end; ``refine_halfwidth``
    (rad) and ``refine_points`` of the grid search; mapping entries."""

    robots: list[str] = field(default_factory=lambda: ["ur10", "lwa4p", "kr16_2"])
    endpoints: dict = field(default_factory=_default_endpoints)
    steps: int = 1000
    overshoot: float = 0.15
    refine_halfwidth: float = 0.1
    refine_points: int = 2001
    mappings: list[dict] = field(default_factory=_default_mappings)


def refine_singular(robot: Robot, q: torch.Tensor, joint: int, halfwidth: float, points: int,
                    levels: int = 3) -> torch.Tensor:
    """Move joint ``joint`` of ``q`` ``(n,)`` to the minimum of ``|det J|`` within ``±halfwidth`` (rad).

    A batched grid search, zoomed ``levels`` times (resolution ``(2 halfwidth / points)^levels``).
    """
    q = q.clone()
    center, width = float(q[joint]), halfwidth
    for _ in range(levels):
        grid = torch.linspace(center - width, center + width, points, dtype=q.dtype, device=q.device)
        batch = q.expand(points, -1).clone()
        batch[:, joint] = grid
        center = float(grid[det_manipulability(robot.jacobian(batch)).argmin()])
        width = 4 * width / (points - 1)
    q[joint] = center
    return q


def run(cfg: SingularPathConfig, out_dir: Path) -> dict:
    """Run the study; writes ``singular_path.csv``, ``singular_path_<robot>.png`` and ``results.json``."""
    out_dir = Path(out_dir)
    mappings = build_mappings(cfg.mappings)
    labels = [mapping_label(m) for m in mappings]
    results, rows = {"study": "fig_5_10_singular_path", "steps": cfg.steps, "robots": {}}, []
    for name in cfg.robots:
        if name not in cfg.endpoints:
            raise ValueError(f"no singular endpoints configured for robot {name!r}; have {sorted(cfg.endpoints)}")
        ends = cfg.endpoints[name]
        robot = load_robot(name)
        kw = dict(dtype=robot.dtype, device=robot.device)
        q_a = refine_singular(robot, torch.tensor(ends["q_a"], **kw), ends["joint_a"], cfg.refine_halfwidth,
                              cfg.refine_points)
        q_b = refine_singular(robot, torch.tensor(ends["q_b"], **kw), ends["joint_b"], cfg.refine_halfwidth,
                              cfg.refine_points)
        s = torch.linspace(-cfg.overshoot, 1.0 + cfg.overshoot, cfg.steps, **kw)
        q = q_a + s[:, None] * (q_b - q_a)
        cache = JacobianInertiaCache(robot, q)
        curves = {}
        for label, m in zip(labels, mappings):
            curves[label] = extreme_singular_values(cache.joint_matrix(m))
        det_ends = det_manipulability(robot.jacobian(torch.stack([q_a, q_b])))
        for k in range(cfg.steps):
            rows.append([name, float(s[k])] + [float(curves[l][i][k]) for l in labels for i in (0, 1)])
        png = plot_curves(name, s, curves, out_dir / f"singular_path_{name}.png")
        inside = (s >= 0) & (s <= 1)
        results["robots"][name] = {
            "q_a": q_a.tolist(), "q_b": q_b.tolist(), "det_J_at_ends": det_ends.tolist(), "png": png.name,
            "max_sigma_max_on_path": {l: float(curves[l][1][inside].max()) for l in labels},
            "min_sigma_min_on_path": {l: float(curves[l][0][inside].min()) for l in labels},
            "median_sigma_min_on_path": {l: float(curves[l][0][inside].median()) for l in labels},
        }
    header = ["robot", "s"] + [f"{l} {w}" for l in labels for w in ("sigma_min", "sigma_max")]
    write_csv(out_dir / "singular_path.csv", header, rows)
    write_json(out_dir / "results.json", results)
    return results


def plot_curves(robot_name: str, s: torch.Tensor, curves: dict, path: Path) -> Path:
    """sigma_min (top) and sigma_max (bottom) against the path parameter, singular ends dashed."""
    plt = pyplot()

    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    tiny = torch.finfo(s.dtype).tiny
    for label, (smin, smax) in curves.items():
        style = dict(lw=1.4) if label.startswith("FD") else dict(lw=2.0, ls="-." if label == "JT" else "-")
        axes[0].semilogy(s.numpy(), smin.clamp(min=tiny).numpy(), label=label, **style)
        axes[1].semilogy(s.numpy(), smax.clamp(min=tiny).numpy(), label=label, **style)
    for ax, title in zip(axes, ("σ_min", "σ_max")):
        for x in (0.0, 1.0):
            ax.axvline(x, color="k", ls="--", lw=0.8)
        ax.set_ylabel(title)
        ax.grid(True, which="major", alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    axes[1].set_xlabel("interpolation parameter s (0, 1: singular configurations)")
    fig.suptitle(f"{robot_name}: Cartesian → joint mappings near singularities (Fig. 5.10)")
    return save_figure(fig, path)
