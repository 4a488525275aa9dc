"""Simulate a batch of insertions with a simple strategy; write a Rerun recording and a plot.

    python scripts/simulate.py                       # 16 peg-in-hole worlds, push + wiggle, 8 s
    python scripts/simulate.py task=toy_brick strategy=push num_worlds=64

Outputs in the Hydra run folder: ``simulation.rrd`` (open with ``python scripts/replay.py FILE``),
``goal_distance.png``, ``final_state.csv``, ``results.json``.
"""

from __future__ import annotations

import csv
import io
import json
import os
import time

import hydra
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402
from tqdm import tqdm  # noqa: E402

from assembly_common.atomic_io import atomic_write, atomic_write_text  # noqa: E402
from assembly_common.warp_runtime import init_warp  # noqa: E402
from warp_assembly.demos.open_loop import push_wrench, wiggle_torque  # noqa: E402
from warp_assembly.sim import AssemblySim, SimParams, status_name  # noqa: E402
from warp_assembly.tasks.library import make_task  # noqa: E402
from warp_assembly.viz.rerun_log import record_batch  # noqa: E402


@hydra.main(config_path="../configs", config_name="simulate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    out = HydraConfig.get().runtime.output_dir
    if cfg.strategy not in ("push", "push_wiggle"):
        raise ValueError(f"strategy must be 'push' or 'push_wiggle', got {cfg.strategy!r}")
    task = make_task(cfg.task.name, **OmegaConf.to_container(cfg.task.kwargs, resolve=True))
    params = SimParams(**{**task.sim_params.to_dict(), **OmegaConf.to_container(cfg.sim.overrides)})
    sim = AssemblySim(task, cfg.num_worlds, params=params, device=cfg.sim.device, threads=cfg.sim.threads)
    g = torch.Generator().manual_seed(cfg.seed)
    state = sim.reset(task.sample_start_poses(cfg.num_worlds, g))
    frames = int(round(cfg.duration_s / params.frame_dt))
    axis = None if cfg.task.strategy_axis is None else tuple(cfg.task.strategy_axis)
    xs = [state.x.cpu().numpy()]
    wall = time.perf_counter()
    for i in tqdm(range(frames), desc=f"{task.name} x{cfg.num_worlds}", unit="frame"):
        f = push_wrench(state.x, cfg.push_force, axis, cfg.aim_stiffness, tuple(cfg.task.aim_point))
        if cfg.strategy == "push_wiggle":
            f += wiggle_torque(sim.time, cfg.num_worlds, cfg.wiggle_torque, cfg.wiggle_hz, device=sim.device)
        state = sim.step(f)
        xs.append(state.x.cpu().numpy())
    wall = time.perf_counter() - wall
    x = np.stack(xs)  # (T+1, B, 7)
    dist = np.linalg.norm(x[:, :, :3], axis=2)
    t = np.arange(len(x)) * params.frame_dt
    success = sim.success().cpu().numpy()

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, dist * 1000, lw=0.8, alpha=0.7)
    ax.axhline(params.success_tolerance * 1000, color="k", ls="--", lw=0.8, label="success tolerance")
    ax.set(xlabel="time [s]", ylabel="goal distance [mm]", yscale="log",
           title=f"{task.name}: {cfg.strategy}, {int(success.sum())}/{cfg.num_worlds} assembled")
    ax.legend()
    fig.tight_layout()
    try:
        atomic_write(os.path.join(out, "goal_distance.png"), lambda tmp: fig.savefig(tmp, dpi=120, format="png"))
    finally:
        plt.close(fig)

    W = min(cfg.record_worlds, cfg.num_worlds)
    record_batch(os.path.join(out, "simulation.rrd"), task, x[:, :W], params.frame_dt)
    status = state.status.cpu().numpy()
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["world", "x", "y", "z", "qw", "qx", "qy", "qz", "goal_distance_m", "success", "status"])
    for b in range(cfg.num_worlds):
        w.writerow([b, *x[-1, b].tolist(), float(dist[-1, b]), bool(success[b]), status_name(status[b])])
    atomic_write_text(os.path.join(out, "final_state.csv"), buf.getvalue())
    results = {
        "task": task.name, "strategy": cfg.strategy, "worlds": cfg.num_worlds, "frames": frames,
        "success_rate": float(success.mean()), "median_final_distance_m": float(np.median(dist[-1])),
        "unstable": {str(k): v for k, v in sim.unstable().items()},
        "wall_s": wall, "env_frames_per_s": cfg.num_worlds * frames / wall,
    }
    atomic_write_text(os.path.join(out, "results.json"), json.dumps(results, indent=2))
    print(json.dumps(results))


if __name__ == "__main__":
    main()
