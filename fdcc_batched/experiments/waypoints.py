"""Fig. 5.15: interpolation to the four corners of a square, FD vs JT in the motion-tracking FDCC (eq. 4.9).

Each corner is a fixed target for ``steps_per_corner`` controller steps of ``iterations`` internal iterations; the
end-effector path (FK of the commands) shows the goal-directed FD path against the distorted JT one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_columns_csv, write_json

from ..control import FDCC, motion_tracking
from ..robot import load_robot


@dataclass
class WaypointsConfig:
    """Fig. 5.15 (``configs/control/fig5_15.yaml``).

    Attributes:
        seed: unused, the experiment has no randomness (kept so every experiment config has one).
        robot: robot name for :func:`~fdcc_batched.robot.load_robot`.
        q0: start configuration (rad).
        square_side: side (m) of the square in the robot's y-z plane, centred at the start position.
        steps_per_corner / iterations: controller steps towards each corner, internal iterations per step.
        dt: virtual time step (s).
        K: stiffness of ``f_n = K dx`` (eq. 4.9), 6 values.
        gamma: end-effector dominance of the FD mapping.
        mappings: mapping names to compare (``fd``, ``jt``, ...).
        smoke: 20 steps per corner and 5 iterations instead (tests).
    """

    seed: int
    robot: str
    q0: list[float]
    square_side: float
    steps_per_corner: int
    iterations: int
    dt: float
    K: list[float]
    gamma: float
    mappings: list[str]
    smoke: bool


def segment_deviation(path: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance (m) of ``path`` ``(T, 3)`` points from the straight segment ``a``-``b`` (each ``(3,)``, m)."""
    ab = b - a
    s = np.clip(((path - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return float(np.linalg.norm(path - (a + s[:, None] * ab), axis=1).max())


def run(cfg: WaypointsConfig, out_dir: str | Path) -> dict:
    """Run every mapping around the square; writes ``results.json``, ``paths.csv`` and ``fig5_15.png``.

    Returns:
        ``{"steps_per_corner", "iterations", <mapping>: {"max_path_deviation_m" (largest deviation from the
        straight legs between corners, the first leg from the start excluded), "deviation_per_leg_m" (4,),
        "final_error_m" (distance to the last corner)}}``.
    """
    out = Path(out_dir)
    steps = 20 if cfg.smoke else cfg.steps_per_corner
    iters = 5 if cfg.smoke else cfg.iterations
    robot = load_robot(cfg.robot)
    q0 = torch.tensor([list(cfg.q0)], dtype=torch.float64)
    z = torch.zeros(1, 6, dtype=torch.float64)
    results, cols = {}, {}
    plt = pyplot()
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
    save_figure(fig, out / "fig5_15.png", dpi=120, tight=False)
    write_columns_csv(out / "paths.csv", cols)
    results = {"steps_per_corner": steps, "iterations": iters, **results}
    write_json(out / "results.json", results)
    return results
