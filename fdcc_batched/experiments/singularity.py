"""Fig. 5.17: free force control (eq. 4.10, plus damping) of the LWA4P pulled to its workspace limit.

The same run for FDCC (``fd``) and admittance through the Jacobian inverse (``ji``) and DLS (``dls``): at the
outstretched-arm singularity the Jacobian inverse commands a joint-velocity spike, the FD mapping (like DLS) stays
bounded and smooth.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_columns_csv, write_json

from ..closed_loop import run_closed_loop
from ..control import FDCC, free_force_control
from ..plant import PlantConfig, SimulatedArm, trapezoid
from ..robot import load_robot


@dataclass
class SingularityConfig:
    """Fig. 5.17 (``configs/control/fig5_17.yaml``).

    Attributes:
        seed: seed of the sensor noise.
        robot: robot name; ``q0``: start configuration (rad).
        rate_hz: control rate (Hz); ``duration``: run length (s).
        pull: the person's pull ``(3,)`` on the handle (N, base frame); ``pull_times``: ramp on, full, release,
            off (s).
        mappings: mapping names to compare (``fd``, ``ji``, ``dls``).
        controller: keyword arguments of :func:`~fdcc_batched.control.free_force_control` (``K_P``, ``dt``, ``D``,
            ``integration``, ``gamma``, ``dls_alpha``).
        force_noise: sensor noise (N, std).
        smoke: 1 s instead of ``duration`` (tests).
    """

    seed: int
    robot: str
    q0: list[float]
    rate_hz: float
    duration: float
    pull: list[float]
    pull_times: list[float]
    mappings: list[str]
    controller: dict[str, Any]
    force_noise: float
    smoke: bool


def run(cfg: SingularityConfig, out_dir: str | Path) -> dict:
    """Pull each controller into the singularity; writes ``results.json``, ``joints.csv`` and ``fig5_17.png``.

    Returns:
        per mapping ``{"peak_joint_velocity_cmd_rad_s", "peak_velocity_change_per_cycle_rad_s" (rad/s, the
        commanded joint velocities from successive commands), "max_reach_m" (largest distance of the controlled
        frame from the base), "t_workspace_limit_s" (first time within 1 mm of that reach)}``.
    """
    out = Path(out_dir)
    robot = load_robot(cfg.robot)
    q0 = torch.tensor([list(cfg.q0)], dtype=torch.float64)
    pull = trapezoid(list(cfg.pull), *cfg.pull_times)
    steps = int(round((1.0 if cfg.smoke else cfg.duration) * cfg.rate_hz))
    c = cfg.controller
    results, cols = {}, {}
    fig, axes = pyplot().subplots(len(cfg.mappings) + 1, 1, figsize=(8, 2.4 * (len(cfg.mappings) + 1)), sharex=True)
    for j, name in enumerate(cfg.mappings):
        arm = SimulatedArm(robot, PlantConfig(rate_hz=cfg.rate_hz, force_noise=cfg.force_noise, seed=cfg.seed), q0)
        ctrl = FDCC(robot, free_force_control(K_P=c["K_P"], dt=c["dt"], integration=c["integration"], D=tuple(c["D"]),
                                              mapping=name, gamma=c["gamma"], dls_alpha=c["dls_alpha"]))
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
    save_figure(fig, out / "fig5_17.png", dpi=120, tight=False)
    write_columns_csv(out / "joints.csv", cols)
    write_json(out / "results.json", results)
    return results
