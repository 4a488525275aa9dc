"""Skill controllers on simulated arms (thesis sections 3.4, 5.3): a trained skill drives batched FDCC arms
that hold the active part.

    python scripts/eval_skill_controller.py                      # shipped toy-brick skill, 16 UR10e arms
    python scripts/eval_skill_controller.py CHECKPOINT trials=1000 time_limit=60
    python scripts/eval_skill_controller.py task=satellite_cube trials=1000 time_limit=60

Writes results.json, trials.csv, traces.png (Fig. 5.22 / 5.24: commanded wrench and relative pose),
distance.png (goal distance, free part in grey), offset.png (success against the start offset) and
cells.rrd (arms, parts, force arrows) into the Hydra run folder. The last stdout line is one JSON object
{"task", "robot", "trials", "success_rate", "median_time_s", "free_part_success_rate", "wall_s", ...}.
"""

from __future__ import annotations

import csv
import io
import json
import sys
import time
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from assembly_common.atomic_io import atomic_write_text  # noqa: E402
from scripts.eval_skill import rewrite_positional  # noqa: E402
from skill_controller.config import cell_from_dict, controller_from_dict, shipped_checkpoint  # noqa: E402
from skill_controller.report import plot_distance, plot_success_vs_offset, plot_traces, record_cells  # noqa: E402
from skill_controller.trials import run_trials  # noqa: E402
from skill_model import SkillPolicy  # noqa: E402
from skill_model.checkpoint import load_skill_model  # noqa: E402
from skill_model.evaluation import evaluate, heldout_starts  # noqa: E402
from warp_assembly.tasks.library import make_task  # noqa: E402


@hydra.main(config_path="../configs", config_name="eval_skill_controller", version_base=None)
def main(cfg: DictConfig) -> None:
    t0 = time.perf_counter()
    torch.set_num_threads(int(cfg.threads))
    out = Path(HydraConfig.get().runtime.output_dir)
    task = make_task(cfg.task.name, **OmegaConf.to_container(cfg.task.kwargs))
    checkpoint = Path(hydra.utils.to_absolute_path(str(cfg.checkpoint))) if cfg.checkpoint else shipped_checkpoint(task.name)
    model = load_skill_model(checkpoint, str(cfg.device))
    cell = cell_from_dict(OmegaConf.to_container(cfg.cell), robot=cfg.robot)
    ctl_cfg = controller_from_dict(OmegaConf.to_container(cfg.controller), seed=int(cfg.seed))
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
        policy = SkillPolicy(model, num_worlds=min(int(cfg.batch), len(starts)), mode=ctl_cfg.mode, hold=hold,
                             strength=intensity.pop(), noise_scale=ctl_cfg.noise_scale, seed=int(cfg.seed),
                             device=str(cfg.device))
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
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out / "trials.csv", buf.getvalue())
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
        **result.extra,
        "failures": summary["failures"],
        "time_quartiles_s": summary["time_quartiles_s"],
        "median_final_distance_mm": summary["median_final_distance_mm"],
        "success_vs_offset": offsets,
        "checkpoint": str(checkpoint),
        "controller": OmegaConf.to_container(cfg.controller),
        **files,
    }
    atomic_write_text(out / "results.json", json.dumps(results, indent=2))
    print(f"{task.name} on {result.trials} {cell.robot} arms: {100 * summary['success_rate']:.1f} % assembled within "
          f"{result.time_limit:g} s (free part: {'-' if free_rate is None else f'{100 * free_rate:.1f} %'}), "
          f"median {summary['median_time_s']} s; results in {out}")
    print(json.dumps({k: results[k] for k in ("task", "robot", "trials", "success_rate", "median_time_s",
                                              "free_part_success_rate", "wall_s", "arm_cycles_per_s")}))


if __name__ == "__main__":
    sys.argv = rewrite_positional(sys.argv)
    main()
