"""Fig. 5.18: compliant sliding of a UR10 on a hard surface, normal force reference 20 N, friction visible.

Compliance control (eq. 4.1) superposes a pose target ``target_height`` above the surface and a downward force
reference from ``force_on``; from ``slide_start`` the pose target moves ``slide_distance`` along -x, so the tool
slides under friction while the normal force stays near its reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from assembly_common.plotting import pyplot, save_figure
from assembly_common.pose import pose_from_matrix
from assembly_common.results import write_columns_csv, write_json

from ..closed_loop import run_closed_loop
from ..control import FDCC, compliance_control
from ..plant import PlantConfig, ServoConfig, SimulatedArm, SurfaceConfig
from ..robot import load_robot


@dataclass
class SlidingConfig:
    """Fig. 5.18 (``configs/control/fig5_18.yaml``).

    Attributes:
        seed: seed of the sensor noise.
        robot: robot name; ``q0``: start configuration (rad), tool pointing down.
        rate_hz: control rate (Hz); ``duration``: run length (s).
        contact_gap: start height (m) of the tool above the surface.
        force_on / target_force: from this time (s) the tool presses down with this force (N).
        target_height: height (m) of the pose target above the surface.
        slide_start / slide_distance: from this time (s) the pose target sits this far (m) along -x.
        controller: keyword arguments of :func:`~fdcc_batched.control.compliance_control` (``K``, ``D``,
            ``K_P``, ``dt``, ``integration``, ``gamma``).
        surface: :class:`~fdcc_batched.plant.SurfaceConfig` fields other than its height and centre.
        servo: :class:`~fdcc_batched.plant.ServoConfig` fields.
        force_noise / torque_noise: sensor noise (N, N m; std).
        smoke: 1.5 s, and only ``duration_s`` and ``first_contact_s`` (tests).
    """

    seed: int
    robot: str
    q0: list[float]
    rate_hz: float
    duration: float
    contact_gap: float
    force_on: float
    target_force: float
    target_height: float
    slide_start: float
    slide_distance: float
    controller: dict[str, Any]
    surface: dict[str, Any]
    servo: dict[str, Any]
    force_noise: float
    torque_noise: float
    smoke: bool


def run(cfg: SlidingConfig, out_dir: str | Path) -> dict:
    """Press and slide; writes ``results.json``, ``forces.csv`` and ``fig5_18.png``.

    Returns:
        ``{"duration_s", "first_contact_s" (None without contact)}`` and, unless ``smoke``, the sensor forces in
        base axes (z flipped so the push reads positive): ``sliding_fz_mean_N`` / ``sliding_fz_std_N`` (from 2 s
        after ``slide_start``), ``presliding_fz_mean_N`` (the 1.5 s before it), ``friction_ratio_fx_over_fz``,
        ``slide_distance_m``, ``peak_slide_speed_m_s`` and ``in_contact_fraction_after_first_contact``.
    """
    out = Path(out_dir)
    robot = load_robot(cfg.robot)
    q0 = torch.tensor([list(cfg.q0)], dtype=torch.float64)
    T0 = robot.fk(q0)
    h = float(T0[0, 2, 3]) - cfg.contact_gap
    surface = SurfaceConfig(height=h, center=(float(T0[0, 0, 3]) - 0.2, float(T0[0, 1, 3])), **cfg.surface)
    plant = PlantConfig(rate_hz=cfg.rate_hz, servo=ServoConfig(**cfg.servo), surface=surface,
                        force_noise=cfg.force_noise, torque_noise=cfg.torque_noise, seed=cfg.seed)
    arm = SimulatedArm(robot, plant, q0)
    c = cfg.controller
    ctrl = FDCC(robot, compliance_control(K=tuple(c["K"]), D=tuple(c["D"]), K_P=c["K_P"], dt=c["dt"],
                                          integration=c["integration"], gamma=c["gamma"]))
    x0 = pose_from_matrix(T0)
    z = torch.zeros(1, 6, dtype=torch.float64)

    def targets(k, t):
        x_d = x0.clone()
        x_d[:, 2] = h + cfg.target_height
        if t >= cfg.slide_start:
            x_d[:, 0] -= cfg.slide_distance
        f_d = z.clone()
        if t >= cfg.force_on:
            f_d[:, 2] = -cfg.target_force  # the tool presses down: it exerts -z on the surface
        return x_d, z, f_d

    duration = 1.5 if cfg.smoke else cfg.duration
    log = run_closed_loop(ctrl, arm, int(round(duration * cfg.rate_hz)), targets, progress=True)
    t = log["t"].numpy()
    # the sensor reads (in its frame S = E) what the tool exerts on the surface; rotate it to the base frame and
    # flip z so the normal push reads +20 N like the thesis' plot
    R = robot.fk(log["q"][:, 0])[:, :3, :3]
    f = torch.einsum("tij,tj->ti", R, log["f"][:, 0, :3]).numpy() * np.array([1.0, 1.0, -1.0])
    x = log["x"][:, 0, :3].numpy()
    res = {"duration_s": float(t[-1] + 1 / cfg.rate_hz)}
    contact = log["gap"][:, 0].numpy() < 0
    res["first_contact_s"] = float(t[np.argmax(contact)]) if contact.any() else None
    if not cfg.smoke:
        sl = (t > cfg.slide_start + 2.0)
        v = np.gradient(x[:, 0], t)
        res.update({
            "sliding_fz_mean_N": float(f[sl, 2].mean()), "sliding_fz_std_N": float(f[sl, 2].std()),
            "presliding_fz_mean_N": float(f[(t > cfg.slide_start - 1.5) & (t < cfg.slide_start), 2].mean()),
            "friction_ratio_fx_over_fz": float(np.abs(f[sl, 0]).mean() / f[sl, 2].mean()),
            "slide_distance_m": float(x[0, 0] - x[-1, 0]), "peak_slide_speed_m_s": float(np.abs(v).max()),
            "in_contact_fraction_after_first_contact": float(contact[np.argmax(contact):].mean()),
        })
    write_columns_csv(out / "forces.csv", {"t": t, "fx": f[:, 0], "fy": f[:, 1], "fz": f[:, 2], "x": x[:, 0],
                                           "z": x[:, 2], "gap": log["gap"][:, 0].numpy()})
    fig, (a0, a1) = pyplot().subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, n in enumerate("xyz"):
        a0.plot(t, f[:, i], lw=1, label=f"f_{n}")
    a0.axhline(cfg.target_force, color="k", ls=":", lw=1, label="f_z reference")
    a0.axvline(cfg.slide_start, color="gray", ls="--", lw=1)
    a0.set(ylabel="measured force, base axes [N]", title=f"Fig. 5.18: UR10 at {cfg.rate_hz:g} Hz sliding with 20 N")
    a0.legend(fontsize=8)
    a1.plot(t, x[:, 0], label="x")
    a1.plot(t, x[:, 2], label="z")
    a1.set(xlabel="t [s]", ylabel="tool position [m]")
    a1.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "fig5_18.png", dpi=120, tight=False)
    write_json(out / "results.json", res)
    return res
