"""Evaluate a trained skill in closed loop in the batched simulator (thesis section 5.1.2).

    python scripts/eval_skill.py outputs/train_skill/.../checkpoint.pt [eval.rollouts=1000] [eval.starts=fixed]

Writes results.json (summary per time limit), rollouts.csv (one row per rollout), boxplot.png (final goal
distance, Fig. 5.4-5.7 bottom), distance.png (goal distance over time, Fig. 5.3) and rollouts.rrd into the
Hydra run folder. The last stdout line is one JSON object with task, rollouts, success_rate,
median_time_s and wall_s (for the longest time limit).

Sweeps (configs/sweep/) set ``train_first=true``: the run trains with scripts/train_skill.py's job into its
own folder first (resuming if a checkpoint is there), then evaluates that checkpoint.
"""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from assembly_common.atomic_io import atomic_write, atomic_write_text
from skill_model import SkillPolicy
from skill_model.checkpoint import load_skill_model
from skill_model.evaluation import evaluate, fixed_start, heldout_starts, plot_boxplots
from warp_assembly.tasks.library import make_task
from warp_assembly.viz.rerun_log import record_batch

VALUE_FLAGS = {"--config-name", "-cn", "--config-path", "-cp", "--config-dir", "-cd", "--cfg", "-c", "--package", "-p",
               "--experimental-rerun", "--info", "-i"}


def rewrite_positional(argv: list[str]) -> list[str]:
    """Turn the one positional argument (a checkpoint path) into the override ``checkpoint=PATH``."""
    out, skip = [argv[0]], False
    for a in argv[1:]:
        if skip or a.startswith("-") or "=" in a:
            skip = a in VALUE_FLAGS
            out.append(a)
        else:
            out.append(f"checkpoint={Path(a).resolve()}")
    return out


def _starts(cfg: DictConfig, task) -> torch.Tensor:
    n = int(cfg.eval.rollouts)
    if cfg.eval.starts == "fixed":
        return fixed_start(task).expand(n, 7).clone()
    if cfg.eval.starts == "mixed":
        return heldout_starts(task, n, int(cfg.seed))
    raise ValueError(f"eval.starts must be 'mixed' or 'fixed', got {cfg.eval.starts!r}")


def _plot_curves(result, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(result.distance_curve.shape[0]) * result.curve_dt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, 1e3 * result.distance_curve[:, :64], lw=0.7, alpha=0.6)
    ax.axhline(0.5, color="g", lw=0.8, ls="--")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to goal [mm]")
    fig.tight_layout()
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    finally:
        plt.close(fig)


@hydra.main(config_path="../configs", config_name="eval_skill", version_base=None)
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(int(cfg.threads))
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    train_results = None
    if cfg.train_first:
        from scripts.train_skill import main as train_main

        train_main(cfg)  # hydra.main passes an explicit config straight through to the job
        train_results = json.loads((out_dir / "results.json").read_text())
        checkpoint = Path(train_results["checkpoint"])
    else:
        checkpoint = Path(hydra.utils.to_absolute_path(str(cfg.checkpoint)))
    if not checkpoint.is_file():
        raise FileNotFoundError(f"checkpoint {checkpoint} does not exist (pass the checkpoint.pt of a train_skill run)")
    task = make_task(cfg.task.name, **OmegaConf.to_container(cfg.task.kwargs))
    ev = cfg.eval
    starts = _starts(cfg, task)
    batch = min(int(ev.batch), len(starts))
    model = load_skill_model(checkpoint, str(cfg.device))
    hold = int(ev.hold) if ev.hold is not None else int(model.config.stride)
    policy = SkillPolicy(model, num_worlds=batch, mode=str(ev.mode), hold=hold, strength=float(ev.strength),
                         noise_scale=float(ev.noise_scale), seed=int(cfg.seed), device=str(cfg.device))
    result = evaluate(policy, task, starts, tuple(float(t) for t in ev.time_limits), device=str(cfg.device),
                      record_worlds=int(ev.record_worlds), progress=bool(cfg.progress), clip_wrench=bool(ev.clip_wrench))
    limit = max(result.limits)
    summaries = {f"{lim:g}s": result.summary(lim) for lim in result.limits}
    rows = result.rows()
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out_dir / "rollouts.csv", buf.getvalue())
    plot_boxplots({cfg.task.name: result}, limit, str(out_dir / "boxplot.png"))
    _plot_curves(result, out_dir / "distance.png")
    rrd = None
    if result.trajectory.shape[1] > 0:
        rrd = record_batch(str(out_dir / "rollouts.rrd"), task, result.trajectory, result.frame_dt)
    top = summaries[f"{limit:g}s"]
    results = {
        "task": cfg.task.name,
        "rollouts": result.rollouts,
        "success_rate": top["success_rate"],
        "median_time_s": top["median_time_s"],
        "wall_s": result.wall_s,
        "rollouts_per_s": result.rollouts / result.wall_s,
        "simulated_s_per_wall_s": result.rollouts * limit / result.wall_s,
        "starts": str(ev.starts),
        "checkpoint": str(checkpoint),
        "mode": str(ev.mode),
        "hold": policy.hold,
        "limits": summaries,
        "train": train_results,
        "rollouts_csv": str(out_dir / "rollouts.csv"),
        "boxplot_png": str(out_dir / "boxplot.png"),
        "distance_png": str(out_dir / "distance.png"),
        "rrd": rrd,
    }
    atomic_write_text(out_dir / "results.json", json.dumps(results, indent=2))
    print(json.dumps(results))


if __name__ == "__main__":
    sys.argv = rewrite_positional(sys.argv)
    main()
