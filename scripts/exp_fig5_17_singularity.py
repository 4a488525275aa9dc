"""Fig. 5.17: free force control (eq. 4.10, plus damping) of the LWA4P pulled to its workspace limit.

The same run for FDCC (``fd``) and admittance through the Jacobian inverse (``ji``) and DLS (``dls``).
Writes results.json (peak and peak-change of commanded joint velocities, reach), joints.csv, fig5_17.png.

    python scripts/exp_fig5_17_singularity.py [smoke=true]
"""

from __future__ import annotations

from pathlib import Path

import hydra
import matplotlib
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from assembly_common.results import write_columns_csv, write_json  # noqa: E402
from fdcc_batched import load_robot  # noqa: E402
from fdcc_batched.control import FDCC, free_force_control  # noqa: E402
from fdcc_batched.plant import PlantConfig, SimulatedArm, trapezoid  # noqa: E402
from fdcc_batched.closed_loop import run_closed_loop  # noqa: E402


@hydra.main(config_path="../configs", config_name="control/fig5_17", version_base=None)
def main(cfg: DictConfig) -> None:
    out = Path(HydraConfig.get().runtime.output_dir)
    robot = load_robot(cfg.robot)
    q0 = torch.tensor([list(cfg.q0)], dtype=torch.float64)
    pull = trapezoid(list(cfg.pull), *cfg.pull_times)
    steps = int(round((1.0 if cfg.smoke else cfg.duration) * cfg.rate_hz))
    c = cfg.controller
    results, cols = {}, {}
    fig, axes = plt.subplots(len(cfg.mappings) + 1, 1, figsize=(8, 2.4 * (len(cfg.mappings) + 1)), sharex=True)
    for j, name in enumerate(cfg.mappings):
        arm = SimulatedArm(robot, PlantConfig(rate_hz=cfg.rate_hz, force_noise=cfg.force_noise, seed=cfg.seed), q0)
        ctrl = FDCC(robot, free_force_control(K_P=c.K_P, dt=c.dt, integration=c.integration, D=tuple(c.D),
                                              mapping=name, gamma=c.gamma, dls_alpha=c.dls_alpha))
        z = torch.zeros(1, 6, dtype=torch.float64)
        x0 = ctrl.pose(q0)
        log = run_closed_loop(ctrl, arm, steps, lambda k, t: (x0, z, z), person=lambda t: torch.tensor(pull.force(t)),
                              progress=True)
        t = log["t"].numpy()
        qd = np.diff(log["q_cmd"][:, 0].numpy(), axis=0, prepend=q0.numpy()) * cfg.rate_hz
        reach = log["x"][:, 0, :3].norm(dim=-1).numpy()
        i_lim = int(np.argmax(reach >= reach.max() - 1e-3))
        results[name] = {"peak_joint_velocity_cmd_rad_s": float(np.abs(qd).max()),
                         "peak_velocity_change_per_cycle_rad_s": float(np.abs(np.diff(qd, axis=0)).max()),
                         "max_reach_m": float(reach.max()), "t_workspace_limit_s": float(t[i_lim])}
        cols.update({f"{name}_qd{i}": qd[:, i] for i in range(robot.dof)})
        cols[f"{name}_reach"] = reach
        ax = axes[j + 1]
        ax.plot(t, qd, lw=1)
        ax.axvline(t[i_lim], color="k", ls="--", lw=1)
        ax.set(ylabel=f"{name.upper()} q̇ cmd [rad/s]")
        if name == cfg.mappings[0]:
            f = -log["f"][:, 0, :3].numpy()  # the person's force on the handle
            axes[0].plot(t, f, lw=1)
            axes[0].axvline(t[i_lim], color="k", ls="--", lw=1)
            axes[0].set(ylabel="applied force [N]", title="Fig. 5.17: LWA4P pulled into its workspace limit")
            cols.update({"t": t, "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2]})
    lim = 2 * max(r["peak_joint_velocity_cmd_rad_s"] for k, r in results.items() if k != "ji")
    for ax in axes[1:]:
        ax.set_ylim(-lim, lim)  # JI leaves the frame: its peak is in results.json
    axes[-1].set(xlabel="t [s]")
    fig.tight_layout()
    fig.savefig(out / "fig5_17.png", dpi=120)
    write_columns_csv(out / "joints.csv", cols)
    write_json(out / "results.json", results)
    print(results)


if __name__ == "__main__":
    main()
