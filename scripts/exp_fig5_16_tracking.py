"""Fig. 5.16: tracking a target moving around a square at constant speed, ``K_P = k_p diag(1,1,1,.1,.1,.1)`` swept.

All gains run in one batch (one robot per ``k_p``). Writes results.json (RMS / max translational and
rotational tracking errors per ``k_p``), tracking.csv and fig5_16.png (paths on top, errors below).

    python scripts/exp_fig5_16_tracking.py [smoke=true]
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
from fdcc_batched.control import FDCC, motion_tracking, pose_error  # noqa: E402


def square_target(start: np.ndarray, side: float, speed: float, t: np.ndarray) -> np.ndarray:
    """Positions ``(T, 3)`` moving at ``speed`` (m/s) around a y-z square of ``side`` (m) from corner ``start``."""
    corners = start + np.array([[0, 0, 0], [0, side, 0], [0, side, side], [0, 0, side], [0, 0, 0]], float)
    s = (speed * t) % (4 * side)
    leg = np.minimum((s // side).astype(int), 3)
    u = (s - leg * side) / side
    return corners[leg] + u[:, None] * (corners[leg + 1] - corners[leg])


@hydra.main(config_path="../configs", config_name="control/fig5_16", version_base=None)
def main(cfg: DictConfig) -> None:
    out = Path(HydraConfig.get().runtime.output_dir)
    torch.manual_seed(cfg.seed)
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
    fig, (a0, a1, a2) = plt.subplots(3, 1, figsize=(7, 10), gridspec_kw={"height_ratios": [2, 1, 1]})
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
    fig.savefig(out / "fig5_16.png", dpi=120)
    write_columns_csv(out / "tracking.csv", cols)
    write_json(out / "results.json", results)
    print(results)


if __name__ == "__main__":
    main()
