"""Fig. 5.19: the KR16's end effector behaves like a spring-damper under a person's pushes (compliance control).

A person's force ``F`` at the handle is balanced by the virtual spring, so the end effector settles at
``dx = F / K`` (eq. 4.1 with ``f_n = 0``) along the push.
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
from ..control import FDCC, compliance_control
from ..plant import PlantConfig, ServoConfig, SimulatedArm, trapezoid
from ..robot import load_robot


@dataclass
class ComplianceConfig:
    """Fig. 5.19 (``configs/control/fig5_19.yaml``).

    Attributes:
        seed: seed of the sensor noise.
        robot: robot name; ``q0``: start configuration (rad).
        rate_hz: control rate (Hz); ``duration``: run length (s).
        pushes: the person's pushes, each ``{"force": (3,) N in the base frame, "times": ramp on, full, release,
            off (s)}``.
        handle: handle point (m) in the tool frame.
        controller: keyword arguments of :func:`~fdcc_batched.control.compliance_control` (``K``, ``D``,
            ``K_P``, ``dt``, ``integration``, ``gamma``).
        servo: :class:`~fdcc_batched.plant.ServoConfig` fields.
        force_noise / torque_noise: sensor noise (N, N m; std).
        smoke: 1.5 s instead of ``duration`` (tests).
    """

    seed: int
    robot: str
    q0: list[float]
    rate_hz: float
    pushes: list[dict[str, Any]]
    duration: float
    handle: list[float]
    controller: dict[str, Any]
    servo: dict[str, Any]
    force_noise: float
    torque_noise: float
    smoke: bool


def run(cfg: ComplianceConfig, out_dir: str | Path) -> dict:
    """Push the end effector; writes ``results.json``, ``compliance.csv`` and ``fig5_19.png``.

    Returns:
        ``{"pushes": [...]}``, one entry per push whose hold phase (1 s after full force until release) lies in
        the run: ``axis``, ``force_N``, mean ``displacement_m`` along the push during the hold,
        ``expected_F_over_K_m`` and ``displacement_std_m``.
    """
    out = Path(out_dir)
    robot = load_robot(cfg.robot)
    q0 = torch.tensor([list(cfg.q0)], dtype=torch.float64)
    pushes = [trapezoid(list(p["force"]), *p["times"]) for p in cfg.pushes]
    plant = PlantConfig(rate_hz=cfg.rate_hz, servo=ServoConfig(**cfg.servo), handle=tuple(cfg.handle),
                        force_noise=cfg.force_noise, torque_noise=cfg.torque_noise, seed=cfg.seed)
    arm = SimulatedArm(robot, plant, q0)
    c = cfg.controller
    ctrl = FDCC(robot, compliance_control(K=tuple(c["K"]), D=tuple(c["D"]), K_P=c["K_P"], dt=c["dt"],
                                          integration=c["integration"], gamma=c["gamma"]))
    x0 = ctrl.pose(q0)
    z = torch.zeros(1, 6, dtype=torch.float64)
    steps = int(round((1.5 if cfg.smoke else cfg.duration) * cfg.rate_hz))
    log = run_closed_loop(ctrl, arm, steps, lambda k, t: (x0, z, z),
                          person=lambda t: torch.tensor(sum(p.force(t) for p in pushes)), progress=True)
    t = log["t"].numpy()
    f = -log["f"][:, 0, :3].numpy()  # the person's force as the sensor sees it (noisy)
    dx = (log["x"][:, 0, :3] - x0[0, :3]).numpy()
    results = {"pushes": []}
    for p, spec in zip(pushes, cfg.pushes):
        hold = (t > spec["times"][1] + 1.0) & (t < spec["times"][2])
        if not hold.any():
            continue
        axis = int(np.argmax(np.abs(spec["force"])))
        # a person's force F at the handle is balanced by the virtual spring: dx = F / K (eq. 4.1, f_n = 0)
        results["pushes"].append({"axis": "xyz"[axis], "force_N": float(spec["force"][axis]),
                                  "displacement_m": float(dx[hold, axis].mean()),
                                  "expected_F_over_K_m": float(spec["force"][axis] / c["K"][axis]),
                                  "displacement_std_m": float(dx[hold, axis].std())})
    write_columns_csv(out / "compliance.csv", {"t": t, **{f"f{n}": f[:, i] for i, n in enumerate("xyz")},
                                               **{f"d{n}": dx[:, i] for i, n in enumerate("xyz")}})
    fig, (a0, a1) = pyplot().subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, n in enumerate("xyz"):
        a0.plot(t, f[:, i], lw=0.8, label=f"f_{n}")
        a1.plot(t, dx[:, i] * 1e3, lw=1, label=f"Δ{n}")
    a0.set(ylabel="measured force [N]", title="Fig. 5.19: KR16 end-effector compliance under human interaction")
    a1.set(xlabel="t [s]", ylabel="displacement [mm]")
    a0.legend(fontsize=8)
    a1.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "fig5_19.png", dpi=120, tight=False)
    write_json(out / "results.json", results)
    return results
