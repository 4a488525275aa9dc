"""Fig. 5.16: tracking a target moving around a square at constant speed, ``K_P = k_p diag(1,1,1,.1,.1,.1)`` swept.

All gains run in one batch (one robot per ``k_p``); many internal iterations make the controller an IK solver,
whose lag behind the moving target shrinks as ``k_p`` grows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_columns_csv, write_json

from ..control import FDCC, motion_tracking, pose_error
from ..robot import load_robot


@dataclass
class TrackingConfig:
    """Fig. 5.16 (``configs/control/fig5_16.yaml``).

    Attributes:
        seed: unused, the experiment has no randomness (kept so every experiment config has one).
        robot: robot name; ``q0``: start configuration (rad).
        square_side: side (m) of the y-z square, first corner at the start position.
        speed: target speed (m/s); ``sample_rate``: target samples = controller steps per second (Hz).
        iterations / dt: internal iterations per step and virtual time step (s).
        k_p: the swept gains, one robot each; ``K``: stiffness of ``f_n = K dx`` (eq. 4.9).
        gamma: end-effector dominance of the FD mapping.
        smoke: only the first 0.5 s of the lap (tests).
    """

    seed: int
    robot: str
    q0: list[float]
    square_side: float
    speed: float
    sample_rate: float
    iterations: int
    dt: float
    k_p: list[float]
    K: float
    gamma: float
    smoke: bool


def square_target(start: np.ndarray, side: float, speed: float, t: np.ndarray) -> np.ndarray:
    """Positions ``(T, 3)`` (m) moving at ``speed`` (m/s) around a y-z square of ``side`` (m) from corner ``start``
    ``(3,)``, at the times ``t`` ``(T,)`` (s)."""
    corners = start + np.array([[0, 0, 0], [0, side, 0], [0, side, side], [0, 0, side], [0, 0, 0]], float)
    s = (speed * t) % (4 * side)
    leg = np.minimum((s // side).astype(int), 3)
    u = (s - leg * side) / side
    return corners[leg] + u[:, None] * (corners[leg + 1] - corners[leg])


def run(cfg: TrackingConfig, out_dir: str | Path) -> dict:
    """Track the moving target with every ``k_p``; writes ``results.json``, ``tracking.csv`` and ``fig5_16.png``.

    Returns:
        ``{"k_p=<k>": {"rms_translation_m", "max_translation_m", "rms_rotation_rad"}}`` per gain, the pose error
        of the commanded configuration against the target after each step.
    """
    out = Path(out_dir)
    robot = load_robot(cfg.robot)
    k_p = torch.tensor(list(cfg.k_p), dtype=torch.float64)
    B = len(k_p)
    q0 = torch.tensor([list(cfg.q0)] * B, dtype=torch.float64)
    K_P = k_p[:, None] * torch.tensor([1, 1, 1, 0.1, 0.1, 0.1], dtype=torch.float64)
    ctrl = FDCC(robot, motion_tracking(K=cfg.K, iterations=cfg.iterations, dt=cfg.dt, gamma=cfg.gamma),
                gains={"K_P": K_P})
    x0 = ctrl.pose(q0)
    duration = 0.5 if cfg.smoke else 4 * cfg.square_side / cfg.speed
    t = np.arange(int(round(duration * cfg.sample_rate))) / cfg.sample_rate
    target = square_target(x0[0, :3].numpy(), cfg.square_side, cfg.speed, t)
    z = torch.zeros(B, 6, dtype=torch.float64)
    state = ctrl.initial_state(q0)
    pos, e_t, e_r = [], [], []
    for k in tqdm(range(len(t)), desc="tracking", leave=False):
        x_d = x0.clone()
        x_d[:, :3] = torch.as_tensor(target[k])
        state = ctrl.step(state, x_d, z, z, state.q, state.q_dot, z).state
        e = pose_error(x_d, ctrl.chain(state.q)[0])
        pos.append(ctrl.pose(state.q)[:, :3].numpy())
        e_t.append(e[:, :3].norm(dim=-1).numpy())
        e_r.append(e[:, 3:].norm(dim=-1).numpy())
    pos, e_t, e_r = np.asarray(pos), np.asarray(e_t), np.asarray(e_r)
    results = {f"k_p={float(k):g}": {"rms_translation_m": float(np.sqrt((e_t[:, i] ** 2).mean())),
                                     "max_translation_m": float(e_t[:, i].max()),
                                     "rms_rotation_rad": float(np.sqrt((e_r[:, i] ** 2).mean()))}
               for i, k in enumerate(k_p)}
    cols = {"t": t, "target_y": target[:, 1], "target_z": target[:, 2]}
    for i, k in enumerate(k_p):
        cols.update({f"y_kp{float(k):g}": pos[:, i, 1], f"z_kp{float(k):g}": pos[:, i, 2],
                     f"err_t_kp{float(k):g}": e_t[:, i], f"err_r_kp{float(k):g}": e_r[:, i]})
    fig, (a0, a1, a2) = pyplot().subplots(3, 1, figsize=(7, 10), gridspec_kw={"height_ratios": [2, 1, 1]})
    a0.plot(target[:, 1], target[:, 2], "k--", lw=1, label="target")
    for i, k in enumerate(k_p):
        a0.plot(pos[:, i, 1], pos[:, i, 2], lw=1, label=f"k_p={float(k):g}")
        a1.semilogy(t, e_t[:, i] + 1e-12, lw=1)
        a2.semilogy(t, e_r[:, i] + 1e-12, lw=1)
    a0.set(xlabel="y [m]", ylabel="z [m]", title=f"Fig. 5.16: {cfg.speed} m/s target at {cfg.sample_rate:g} Hz")
    a0.axis("equal")
    a0.legend(fontsize=7)
    a1.set(ylabel="translation error [m]")
    a2.set(ylabel="rotation error [rad]", xlabel="t [s]")
    fig.tight_layout()
    save_figure(fig, out / "fig5_16.png", dpi=120, tight=False)
    write_columns_csv(out / "tracking.csv", cols)
    write_json(out / "results.json", results)
    return results
