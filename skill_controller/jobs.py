"""The skill-controller evaluation as a function of a Hydra config (``configs/eval_skill_controller.yaml``).

``scripts/eval_skill_controller.py`` is its thin entry point.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from assembly_common.results import write_csv
from skill_controller.config import cell_from_dict, controller_from_dict, shipped_checkpoint
from skill_controller.report import plot_distance, plot_success_vs_offset, plot_traces, record_cells
from skill_controller.trials import run_trials
from skill_model import SkillPolicy
from skill_model.checkpoint import load_skill_model
from skill_model.evaluation import evaluate, heldout_starts
from skill_model.window_policy import WindowedSkillPolicy, resolve_window
from warp_assembly.tasks.library import make_task


def eval_job(cfg: DictConfig, out: Path) -> dict:
    """Run ``cfg.trials`` skill-controller trials (and the free part on the same starts); returns results.json's dict.

    Writes trials.csv, traces.png, distance.png, offset.png and cells.rrd into ``out``.
    """
    t0 = time.perf_counter()
    torch.set_num_threads(int(cfg.threads))
    task = make_task(cfg.task.name, **OmegaConf.to_container(cfg.task.kwargs))
    checkpoint = Path(to_absolute_path(str(cfg.checkpoint))) if cfg.checkpoint else shipped_checkpoint(task.name)
    model = load_skill_model(checkpoint, str(cfg.device))
    cell = cell_from_dict(OmegaConf.to_container(cfg.cell), robot=cfg.robot)
    controller = OmegaConf.to_container(cfg.controller, resolve=True)
    controller["window"] = resolve_window(controller.get("window"), checkpoint, "controller.window")
    ctl_cfg = controller_from_dict(controller, seed=int(cfg.seed))
    starts = heldout_starts(task, int(cfg.trials), int(cfg.seed))
    result = run_trials(model, task, starts, cell, ctl_cfg, time_limit=float(cfg.time_limit), batch=int(cfg.batch),
                        device=str(cfg.device), record_worlds=int(cfg.record_worlds), threads=int(cfg.threads),
                        progress=bool(cfg.progress))
    summary = result.summary()

    free = None
    if cfg.free_part:
        intensity = set(ctl_cfg.intensity)
        if len(intensity) != 1:
            raise ValueError("the free-part comparison needs a scalar intensity (the simulator's strength)")
        hold = max(int(round(100.0 / result.skill_rate_hz)), 1)
        kwargs = dict(mode=ctl_cfg.mode, hold=hold, strength=intensity.pop(), noise_scale=ctl_cfg.noise_scale,
                      seed=int(cfg.seed), device=str(cfg.device))
        batch = min(int(cfg.batch), len(starts))
        policy = (SkillPolicy(model, num_worlds=batch, **kwargs) if ctl_cfg.window is None
                  else WindowedSkillPolicy(model, batch, ctl_cfg.window, **kwargs))
        free = evaluate(policy, task, starts, (float(cfg.time_limit),), device=str(cfg.device), record_worlds=0,
                        progress=bool(cfg.progress), clip_wrench=ctl_cfg.clip_wrench)

    rows = []
    for i in range(result.trials):
        row = {"trial": i, **{f"start_{k}": float(v) for k, v in zip(("x", "y", "z", "qw", "qx", "qy", "qz"), result.starts[i])},
               "time_to_success_s": float(result.time_to_success[i]), "final_distance_mm": 1e3 * float(result.final_distance[i]),
               "failure": result.failure[i]}
        if free is not None:
            row["free_part_time_to_success_s"] = float(free.time_to_success[i])
        rows.append(row)
    write_csv(out / "trials.csv", list(rows[0]), [list(r.values()) for r in rows])
    files = {"trials_csv": str(out / "trials.csv")}
    if result.trace["x"].size:
        files["traces_png"] = plot_traces(result, str(out / "traces.png"))
        files["rrd"] = record_cells(str(out / "cells.rrd"), task, cell, result)
    files["distance_png"] = plot_distance(result, str(out / "distance.png"),
                                          None if free is None else free.distance_curve, 0.0 if free is None else free.curve_dt)
    nominal = np.array([*task.start.nominal, 1.0, 0.0, 0.0, 0.0])  # the start sampler's centre, level
    offsets = plot_success_vs_offset(result, nominal, str(out / "offset.png"))
    files["offset_png"] = str(out / "offset.png")

    free_rate = None if free is None else float(free.success(float(cfg.time_limit)).mean())
    results = {
        "task": task.name,
        "robot": cell.robot,
        "trials": result.trials,
        "success_rate": summary["success_rate"],
        "median_time_s": summary["median_time_s"],
        "free_part_success_rate": free_rate,
        "wall_s": time.perf_counter() - t0,
        "time_limit_s": result.time_limit,
        "transfer_ratio": None if not free_rate else summary["success_rate"] / free_rate,
        "free_part_median_time_s": None if free is None else free.summary(float(cfg.time_limit))["median_time_s"],
        "arm_cycles_per_s": summary["arm_cycles_per_s"],
        "trials_wall_s": result.wall_s,
        "skill_rate_hz": result.skill_rate_hz,
        "control_rate_hz": result.control_rate_hz,
        "window": ctl_cfg.window,
        **result.extra,
        "failures": summary["failures"],
        "time_quartiles_s": summary["time_quartiles_s"],
        "median_final_distance_mm": summary["median_final_distance_mm"],
        "success_vs_offset": offsets,
        "checkpoint": str(checkpoint),
        "controller": OmegaConf.to_container(cfg.controller, resolve=True),
        **files,
    }
    return results
