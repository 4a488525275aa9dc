"""Fig. 5.15: interpolation to the four corners of a square, FD vs JT in the motion-tracking FDCC (eq. 4.9).

Each corner is a fixed target for ``steps_per_corner`` controller steps of ``iterations`` internal
iterations; the end-effector path (FK of the commands) shows goal-directed FD vs distorted JT paths.
Writes results.json (path deviation from the straight corner-to-corner lines), paths.csv, fig5_15.png.

    python scripts/exp_fig5_15_waypoints.py [steps_per_corner=200] [smoke=true]
"""

from __future__ import annotations

from pathlib import Path

import hydra
import matplotlib
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from tqdm import tqdm

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from assembly_common.results import write_columns_csv, write_json  # noqa: E402
from fdcc_batched import load_robot  # noqa: E402
from fdcc_batched.control import FDCC, motion_tracking  # noqa: E402


def segment_deviation(path: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance (m) of ``path`` ``(T, 3)`` points from the straight segment ``a``-``b``."""
    ab = b - a
    s = np.clip(((path - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return float(np.linalg.norm(path - (a + s[:, None] * ab), axis=1).max())


@hydra.main(config_path="../configs", config_name="control/fig5_15", version_base=None)
def main(cfg: DictConfig) -> None:
    out = Path(HydraConfig.get().runtime.output_dir)
    torch.manual_seed(cfg.seed)
    steps = 20 if cfg.smoke else cfg.steps_per_corner
    iters = 5 if cfg.smoke else cfg.iterations
    robot = load_robot(cfg.robot)
    q0 = torch.tensor([list(cfg.q0)], dtype=torch.float64)
    z = torch.zeros(1, 6, dtype=torch.float64)
    results, cols = {}, {}
    fig, ax = plt.subplots(figsize=(6, 6))
    for name in cfg.mappings:
        ctrl = FDCC(robot, motion_tracking(K=tuple(cfg.K), iterations=iters, dt=cfg.dt, mapping=name, gamma=cfg.gamma))
        x0 = ctrl.pose(q0)
        h = cfg.square_side / 2
        corners = [x0.clone() for _ in range(4)]
        for c, (dy, dz) in zip(corners, [(-h, -h), (h, -h), (h, h), (-h, h)]):  # counter-clockwise seen from +x
            c[0, 1] += dy
            c[0, 2] += dz
        state = ctrl.initial_state(q0)
        path = [x0[0, :3].numpy()]
        for corner in tqdm(corners, desc=name, leave=False):
            for _ in range(steps):
                state = ctrl.step(state, corner, z, z, state.q, state.q_dot, z).state
                path.append(ctrl.pose(state.q)[0, :3].numpy())
        path = np.asarray(path)
        pts = [c[0, :3].numpy() for c in corners]
        devs = [segment_deviation(path[1 + i * steps: 1 + (i + 1) * steps], pts[i - 1] if i else path[0], pts[i])
                for i in range(4)]
        err = float(np.linalg.norm(path[-1] - pts[-1]))
        results[name] = {"max_path_deviation_m": max(devs[1:]), "deviation_per_leg_m": devs, "final_error_m": err}
        cols.update({f"{name}_y": path[:, 1], f"{name}_z": path[:, 2], f"{name}_x": path[:, 0]})
        ax.plot(path[:, 1], path[:, 2], label=f"{name.upper()} (max dev {max(devs[1:]) * 1e3:.1f} mm)")
    sq = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]]) + x0[0, 1:3].numpy()
    ax.plot(sq[:, 0], sq[:, 1], "k:", lw=1, label="square")
    ax.set(xlabel="y [m]", ylabel="z [m]", title=f"Fig. 5.15: {steps} steps/corner, {iters} iterations, Δt={cfg.dt}s")
    ax.axis("equal")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fig5_15.png", dpi=120)
    write_columns_csv(out / "paths.csv", cols)
    write_json(out / "results.json", {"steps_per_corner": steps, "iterations": iters, **results})
    print(results)


if __name__ == "__main__":
    main()
