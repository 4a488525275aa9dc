"""Contact-stability map of FDCC force control: largest stable ``K_P`` vs control rate and contact stiffness.

For each rate one batch of ``n_gains x n_stiffness`` UR10s presses on a stiff surface with ``f^d = 10 N``
(free force control, instantaneous integration, servo lag and one cycle of latency). Writes results.json
(largest stable gain per rate and stiffness), stability.csv and stability_map.png.

    python scripts/exp_stability_map.py [smoke=true]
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

from fdcc_batched import load_robot  # noqa: E402
from fdcc_batched.control import FDCC, free_force_control, pose_from_matrix  # noqa: E402
from fdcc_batched.control.results import write_csv, write_json  # noqa: E402
from fdcc_batched.plant import PlantConfig, ServoConfig, SimulatedArm, SurfaceConfig  # noqa: E402
from fdcc_batched.plant.loop import run_closed_loop  # noqa: E402


def largest_stable(stable: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """Per stiffness column of ``stable`` ``(G, S)``: the largest gain below which every gain is stable (nan if none)."""
    out = np.full(stable.shape[1], np.nan)
    for s in range(stable.shape[1]):
        bad = np.nonzero(~stable[:, s])[0]
        first_bad = bad[0] if len(bad) else len(gains)
        if first_bad > 0:
            out[s] = gains[first_bad - 1]
    return out


@hydra.main(config_path="../configs", config_name="control/stability_map", version_base=None)
def main(cfg: DictConfig) -> None:
    out = Path(HydraConfig.get().runtime.output_dir)
    robot = load_robot(cfg.robot)
    nG, nS = (5, 4) if cfg.smoke else (cfg.n_gains, cfg.n_stiffness)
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
    results, cols = {"gains": gains.tolist(), "stiffness_N_per_m": stiff.tolist(), "robots_per_rate": B}, {}
    fig, ax = plt.subplots(figsize=(7, 5))
    for rate in tqdm(rates, desc="rates"):
        plant = PlantConfig(rate_hz=rate, servo=ServoConfig(**cfg.servo), surface=surface, force_noise=cfg.force_noise,
                            seed=cfg.seed)
        arm = SimulatedArm(robot, plant, q0, surface_stiffness=k_b)
        ctrl = FDCC(robot, free_force_control(K_P=1.0, dt=cfg.dt), gains={"K_P": g_b[:, None].repeat(1, 6)})
        steps = int(round((0.3 if cfg.smoke else cfg.duration) * rate))
        log = run_closed_loop(ctrl, arm, steps, lambda k, t: (x0, z, f_d), log=("f_contact",))
        fz = log["f_contact"][-max(steps // 4, 1):, :, 2]
        # unstable = force oscillation (chatter, bouncing off the surface) or blow-up; slow gains only converge late
        ok = torch.isfinite(fz).all(0) & (fz.std(0) < cfg.stable_std) & (fz.amax(0) < 3 * cfg.target_force)
        converged = ok & ((fz.mean(0) - cfg.target_force).abs() < cfg.stable_error)
        stable = ok.numpy().reshape(nG, nS)
        best = largest_stable(stable, gains)
        results[f"{rate:g}Hz"] = {"largest_stable_K_P": [None if np.isnan(v) else float(v) for v in best],
                                  "stable_fraction": float(stable.mean()),
                                  "converged_fraction": float(converged.double().mean())}
        cols[f"largest_stable_K_P_{rate:g}Hz"] = best
        ax.loglog(stiff, best, marker=".", label=f"{rate:g} Hz")
    cols["stiffness_N_per_m"] = stiff
    ax.set(xlabel="contact stiffness [N/m]", ylabel="largest stable K_P",
           title=f"Contact stability, {B} robots per rate, f_d = {cfg.target_force:g} N")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "stability_map.png", dpi=120)
    write_csv(out / "stability.csv", cols)
    write_json(out / "results.json", results)
    print({k: v for k, v in results.items() if k.endswith("Hz")})


if __name__ == "__main__":
    main()
