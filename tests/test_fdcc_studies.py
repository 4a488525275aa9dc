"""Section 5.2 studies: each smoke config runs and writes its files; PSO and the study helpers."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from fdcc_batched import load_robot
from fdcc_batched.studies.pso import PSOConfig, particle_swarm_minimize
from fdcc_batched.studies import conditioning, heatmaps, near_singular, singular_path, timing
from fdcc_batched.studies.common import det_manipulability, make_config

ROOT = Path(__file__).resolve().parents[1]


def smoke_config(name, cls):
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base=None):
        cfg = compose(config_name=f"{name}_smoke")
    return make_config(cls, OmegaConf.to_container(cfg, resolve=True))


def test_heatmaps_smoke(tmp_path):
    res = heatmaps.run(smoke_config("study_heatmaps", heatmaps.HeatmapConfig), tmp_path)
    assert {p.name for p in tmp_path.iterdir()} >= {"results.json", "heatmaps.csv", "heatmaps_ur10.png"}
    ur10 = res["robots"]["ur10"]["mappings"]
    assert ur10["JI"]["max_abs_mean_minus_identity"] < 1e-9
    # JT's strongest configuration dependence is the angular x-y coupling (section 5.2.2)
    assert ur10["JT"]["std_rx_ry"] > 2 * ur10["JT"]["std_offdiag_excluding_rx_ry"]
    assert ur10["FD γ=1"]["mean_offdiag_std"] < ur10["JT"]["mean_offdiag_std"]
    assert json.loads((tmp_path / "results.json").read_text())["n_configs"] == 2000


def test_singular_path_smoke(tmp_path):
    res = singular_path.run(smoke_config("study_singular_path", singular_path.SingularPathConfig), tmp_path)
    assert (tmp_path / "singular_path_ur10.png").is_file() and (tmp_path / "singular_path.csv").is_file()
    r = res["robots"]["ur10"]
    assert max(r["det_J_at_ends"]) < 1e-10
    assert r["max_sigma_max_on_path"]["JI"] > 10 * r["max_sigma_max_on_path"]["FD γ=1000"]


def test_conditioning_smoke(tmp_path):
    res = conditioning.run(smoke_config("study_conditioning", conditioning.ConditioningConfig), tmp_path)
    assert (tmp_path / "conditioning.png").is_file() and (tmp_path / "conditioning.csv").is_file()
    fd = list(res["robots"]["ur10"]["fd_median_kappa"].values())
    dls = list(res["robots"]["ur10"]["dls_median_kappa"].values())
    assert fd[0] > fd[1] > fd[2] >= 1.0 and dls[0] > dls[1] > dls[2] >= 1.0


def test_near_singular_smoke(tmp_path):
    res = near_singular.run(smoke_config("study_near_singular", near_singular.NearSingularConfig), tmp_path)
    for f in ("relative_manipulability.png", "relative_instability.png", "tradeoff.png", "near_singular.csv",
              "near_singular_configs_ur10.csv"):
        assert (tmp_path / f).is_file()
    r = res["robots"]["ur10"]
    assert r["fraction_below_threshold"] == 1.0
    # DLS with alpha -> 0 tends to the pseudoinverse: relative manipulability -> 1
    assert r["dls"]["0.0001"]["rel_manipulability_mean"] > 0.99


def test_timing_smoke(tmp_path):
    res = timing.run(smoke_config("study_timing", timing.TimingConfig), tmp_path)
    assert (tmp_path / "timing_ur10.png").is_file() and (tmp_path / "timing.csv").is_file()
    med = res["robots"]["ur10"]["median_us_batch_1"]
    assert set(med) == {"JI", "JT", "DLS α=0.1", "SDLS", "FD γ=10", "FD γ=10 (fused)"}
    assert all(v > 0 for v in med.values())


@pytest.mark.long
def test_study_script_writes_into_hydra_run_dir(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "scripts" / "study_conditioning.py"), "--config-name",
                    "study_conditioning_smoke", f"hydra.run.dir={tmp_path}"], check=True, cwd=ROOT,
                   capture_output=True)
    assert json.loads((tmp_path / "results.json").read_text())["study"] == "fig_5_11_conditioning"
    assert (tmp_path / "conditioning.png").is_file()


def test_make_config_rejects_unknown_keys():
    with pytest.raises(ValueError, match=r"unknown keys \['n_confgs'\]"):
        make_config(heatmaps.HeatmapConfig, {"n_confgs": 3})


# ---------------------------------------------------------------- PSO and helpers

def test_pso_minimises_a_shifted_sphere():
    target = torch.tensor([0.3, -1.1, 2.0], dtype=torch.float64)
    res = particle_swarm_minimize(lambda x: ((x - target) ** 2).sum(-1), 16, torch.full((3,), -3.0, dtype=torch.float64),
                                  torch.full((3,), 3.0, dtype=torch.float64), torch.Generator().manual_seed(0),
                                  PSOConfig(n_particles=16, iterations=100))
    assert res.best_x.shape == (16, 3)
    assert (res.best_x - target).abs().max() < 1e-3
    assert bool((res.history[1:] <= res.history[:-1]).all())  # the median best never gets worse


@pytest.mark.parametrize("name", ["ur10", "kr16_2"])
def test_pso_finds_near_singular_configurations(name):
    robot = load_robot(name)
    q, manip = near_singular.find_near_singular(robot, 16, torch.Generator().manual_seed(1),
                                                PSOConfig(n_particles=16, iterations=120, periodic=True), 1e-5)
    assert manip.shape == (16,) and bool((manip <= 1e-5).all())
    torch.testing.assert_close(manip, det_manipulability(robot.jacobian(q)), atol=1e-15, rtol=1e-9)
    assert bool((q.abs() <= math.pi).all())


def test_refine_singular_snaps_onto_the_wrist_singularity():
    robot = load_robot("ur10")
    q = singular_path.refine_singular(robot, torch.tensor([1.0, -0.8, 1.5, -1.3, 0.07, -0.6], dtype=torch.float64),
                                      joint=4, halfwidth=0.1, points=201)
    assert abs(float(q[4])) < 1e-6
    assert float(det_manipulability(robot.jacobian(q[None]))[0]) < 1e-7


def test_median_without_outliers():
    x = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0, 1e9, float("inf")], dtype=torch.float64)
    med, dropped = conditioning.median_without_outliers(x)
    assert med == 3.0 and dropped == 2
