"""Contact-stability map of FDCC force control: largest stable ``K_P`` vs control rate and contact stiffness.

For each rate one batch of ``n_gains x n_stiffness`` UR10s starts ``start_gap`` above a stiff surface and presses
with ``f^d = target_force`` (free force control, eq. 4.10, instantaneous integration on the controller's own
state; servo lag and one cycle of command latency in the plant). Every robot is classified from its run
(:func:`~fdcc_batched.plant.stability.classify`):

* ``no_contact``: never touched the surface (a low gain moves only ``K_P |f^d| dt^2 / m`` per cycle);
* ``unstable``: diverged, bounced off after touching, or still oscillating without decay at the end;
* ``settling``: in contact and approaching monotonically, but not yet within ``settle_tol`` of the target;
* ``stable``: in contact and within ``settle_tol`` of the target over the last ``settle_window`` of the run.

The largest stable ``K_P`` of a stiffness is the largest ``stable`` gain below the smallest ``unstable`` one. The
theoretical limit comes from the same loop linearised in contact: one cycle of the plant is linear in
(tool height, its velocity, the servo set point, the controller's command), so the largest gain with spectral
radius < 1 is found by bisection (:func:`~fdcc_batched.plant.stability.theory_gain_limit`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from assembly_common.plotting import pyplot, save_figure
from assembly_common.pose import pose_from_matrix
from assembly_common.results import write_columns_csv, write_json

from ..chain_model import ChainModel
from ..closed_loop import run_closed_loop
from ..control import FDCC, free_force_control
from ..plant import PlantConfig, ServoConfig, SimulatedArm, SurfaceConfig
from ..plant.stability import CLASSES, classify, largest_stable, theory_gain_limit
from ..robot import load_robot
from ..virtual_model import VirtualModel


@dataclass
class StabilityMapConfig:
    """The stability map (``configs/control/stability_map.yaml``).

    Attributes:
        seed: seed of the sensor noise.
        robot: robot name; ``q0``: start configuration (rad), tool pointing down.
        rates_hz: control rates (Hz), one batch each.
        stiffness_range / n_stiffness: effective contact stiffness (N/m), log-spaced.
        gain_range / n_gains: ``K_P`` of ``f_c = K_P f_n`` (eq. 4.8), log-spaced.
        duration: run length (s) per rate.
        target_force: pressing force (N).
        start_gap: start height (m) of the tool above the surface.
        dt: virtual time step (s).
        servo: :class:`~fdcc_batched.plant.ServoConfig` fields.
        force_noise: sensor noise (N, std).
        settle_tol / settle_window: ``|f - f^d|`` (N) below which the final window (s) counts as stable.
        smoke: a 6 x 4 grid, 0.3 s and the first two rates (tests).
    """

    seed: int
    robot: str
    q0: list[float]
    rates_hz: list[float]
    stiffness_range: list[float]
    n_stiffness: int
    gain_range: list[float]
    n_gains: int
    duration: float
    target_force: float
    start_gap: float
    dt: float
    servo: dict[str, Any]
    force_noise: float
    settle_tol: float
    settle_window: float
    smoke: bool


def run(cfg: StabilityMapConfig, out_dir: str | Path) -> dict:
    """Classify every (rate, gain, stiffness); writes ``results.json``, ``stability.csv``, ``classes.csv`` and
    ``stability_map.png``.

    Returns:
        ``{"gains" (nG,), "stiffness_N_per_m" (nS,), "robots_per_rate", "lambda_inv_zz_per_kg" (the start pose's
        Cartesian mobility along z, 1/kg), "classes"}`` and per rate ``"<rate>Hz": {"largest_stable_K_P" (nS,),
        None where no gain is stable), "theory_K_P" (nS,), "class_counts", "median_ratio_to_theory"}``.
    """
    out = Path(out_dir)
    robot = load_robot(cfg.robot)
    nG, nS = (6, 4) if cfg.smoke else (cfg.n_gains, cfg.n_stiffness)
    rates = list(cfg.rates_hz)[:2] if cfg.smoke else list(cfg.rates_hz)
    gains = np.logspace(*np.log10(cfg.gain_range), nG)
    stiff = np.logspace(*np.log10(cfg.stiffness_range), nS)
    B = nG * nS
    g_b = torch.tensor(np.repeat(gains, nS), dtype=torch.float64)
    k_b = torch.tensor(np.tile(stiff, nG), dtype=torch.float64)
    q0 = torch.tensor([list(cfg.q0)] * B, dtype=torch.float64)
    T0 = robot.fk(q0[:1])
    h = float(T0[0, 2, 3]) - cfg.start_gap
    surface = SurfaceConfig(height=h, center=(float(T0[0, 0, 3]), float(T0[0, 1, 3])))
    x0 = pose_from_matrix(robot.fk(q0))
    z = torch.zeros(B, 6, dtype=torch.float64)
    f_d = z.clone()
    f_d[:, 2] = -cfg.target_force
    ctrl_cfg = free_force_control(K_P=1.0, dt=cfg.dt)
    # the controller's Cartesian mobility along z at the start: Delta z = Lambda^-1_zz K_P dt^2 e per cycle
    _, J, H = ChainModel(robot, VirtualModel(ctrl_cfg.gamma))(q0[:1])
    mobility = float((J @ torch.linalg.solve(H, J.transpose(-1, -2)))[0, 2, 2])
    servo = ServoConfig(**cfg.servo)
    results = {"gains": gains.tolist(), "stiffness_N_per_m": stiff.tolist(), "robots_per_rate": B,
               "lambda_inv_zz_per_kg": mobility, "classes": list(CLASSES)}
    cols = {"stiffness_N_per_m": stiff}
    class_cols = {"gain": np.repeat(gains, nS), "stiffness_N_per_m": np.tile(stiff, nG)}
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, rate in enumerate(tqdm(rates, desc="rates")):
        plant = PlantConfig(rate_hz=rate, servo=servo, surface=surface, force_noise=cfg.force_noise, seed=cfg.seed)
        arm = SimulatedArm(robot, plant, q0, surface_stiffness=k_b)
        ctrl = FDCC(robot, ctrl_cfg, gains={"K_P": g_b[:, None].repeat(1, 6)})
        steps = int(round((0.3 if cfg.smoke else cfg.duration) * rate))
        log = run_closed_loop(ctrl, arm, steps, lambda k, t: (x0, z, f_d), log=("f_contact", "gap"))
        f_z = log["f_contact"][:, :, 2].numpy()
        gap = log["gap"].numpy()
        cls = classify(f_z, gap, cfg.target_force, cfg.settle_tol, int(round(cfg.settle_window * rate)))
        grid = cls.reshape(nG, nS)
        best = largest_stable(grid, gains)
        theory = np.array([theory_gain_limit(k, surface.damping, 1.0 / rate, servo) for k in stiff]) / (
            cfg.dt**2 * mobility)
        counts = {c: int((cls == j).sum()) for j, c in enumerate(CLASSES)}
        results[f"{rate:g}Hz"] = {"largest_stable_K_P": [None if np.isnan(v) else float(v) for v in best],
                                  "theory_K_P": theory.tolist(), "class_counts": counts,
                                  "median_ratio_to_theory": float(np.nanmedian(best / theory))}
        cols[f"largest_stable_K_P_{rate:g}Hz"] = best
        cols[f"theory_K_P_{rate:g}Hz"] = theory
        class_cols[f"class_{rate:g}Hz"] = cls
        ax.loglog(stiff, best, marker=".", color=colors[i % len(colors)], label=f"{rate:g} Hz, simulated")
        ax.loglog(stiff, theory, "--", color=colors[i % len(colors)], lw=1, label=f"{rate:g} Hz, linear theory")
    ax.set(xlabel="effective contact stiffness k [N/m]", ylabel="largest stable K_P",
           title=f"Contact stability of FDCC force control, {B} UR10s per rate, f_d = {cfg.target_force:g} N")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "stability_map.png", dpi=120, tight=False)
    write_columns_csv(out / "stability.csv", cols)
    write_columns_csv(out / "classes.csv", class_cols)
    write_json(out / "results.json", results)
    return results
