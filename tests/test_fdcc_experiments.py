"""What each control figure shows (Fig. 5.15-5.19 and the stability map), asserted on the package's ``run``.

Each test runs its experiment from the shipped config (``configs/control/*.yaml``), shortened where the property
shows earlier, and checks the claim of docs/fdcc_control.md that the figure illustrates, with bounds wide enough
for the sensor noise but narrow enough that a wrong mapping, gain or frame would fail them.
"""

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from fdcc_batched.experiments import compliance, singularity, sliding, stability_map, tracking, waypoints
from fdcc_batched.studies.common import make_config

ROOT = Path(__file__).resolve().parents[1]


def _config(cls, name: str, **overrides):
    """The experiment config ``cls`` from ``configs/control/<name>.yaml`` (its Hydra run folder dropped)."""
    cfg = OmegaConf.load(ROOT / "configs" / "control" / f"{name}.yaml")
    del cfg["hydra"]
    values = OmegaConf.to_container(cfg, resolve=True)
    unknown = set(overrides) - set(values)
    assert not unknown, f"overrides {sorted(unknown)} are not keys of {name}.yaml"
    return make_config(cls, {**values, **overrides})


def test_fig5_15_fd_interpolates_straight_where_jt_distorts(tmp_path):
    # the shipped config (100 steps x 50 iterations per corner) runs in seconds on the fused kernel
    res = waypoints.run(_config(waypoints.WaypointsConfig, "fig5_15"), tmp_path)
    fd, jt = res["fd"], res["jt"]
    # docs: max deviation from the straight legs FD 1.3 mm, JT 61.7 mm; final error FD 0.04 mm, JT 16 mm
    assert fd["max_path_deviation_m"] < 3e-3
    assert jt["max_path_deviation_m"] > 0.03
    assert fd["max_path_deviation_m"] < 0.1 * jt["max_path_deviation_m"]
    assert fd["final_error_m"] < 1e-3 < 5e-3 < jt["final_error_m"]
    assert (tmp_path / "results.json").is_file() and (tmp_path / "paths.csv").is_file()


def test_fig5_16_tracking_error_falls_monotonically_with_k_p(tmp_path):
    res = tracking.run(_config(tracking.TrackingConfig, "fig5_16", smoke=True), tmp_path)
    by_gain = sorted(res.items(), key=lambda kv: float(kv[0].split("=")[1]))
    rms = np.array([v["rms_translation_m"] for _, v in by_gain])
    peak = np.array([v["max_translation_m"] for _, v in by_gain])
    # docs: RMS translation error 39 mm (k_p = 0.5) -> 1.2 mm (10) -> 0.007 mm (50) over the full lap
    assert np.all(np.diff(rms) < 0) and np.all(np.diff(peak) < 0)
    assert rms[0] > 0.01 and rms[-1] < 1e-4
    assert np.all(peak >= rms)
    # the target orientation is constant: only the position lags
    assert max(v["rms_rotation_rad"] for _, v in by_gain) < 1e-3


def test_fig5_17_fd_stays_bounded_at_the_workspace_limit_where_ji_spikes(tmp_path):
    # the arm reaches its 0.655 m limit at ~2.1 s under the 20 N pull; 3 s of the 9 s run show the spike
    res = singularity.run(_config(singularity.SingularityConfig, "fig5_17", duration=3.0), tmp_path)
    fd, ji, dls = res["fd"], res["ji"], res["dls"]
    reach = [r["max_reach_m"] for r in (fd, ji, dls)]
    assert min(reach) > 0.65 and max(reach) - min(reach) < 1e-3  # all three are pulled into the limit
    # docs: peak commanded joint velocity FD 4.5 rad/s (largest change 0.76 rad/s per cycle), DLS 3.9, JI 381
    assert fd["peak_joint_velocity_cmd_rad_s"] < 10.0
    assert fd["peak_velocity_change_per_cycle_rad_s"] < 2.0
    assert ji["peak_joint_velocity_cmd_rad_s"] > 20 * fd["peak_joint_velocity_cmd_rad_s"]
    assert ji["peak_velocity_change_per_cycle_rad_s"] > 100 * fd["peak_velocity_change_per_cycle_rad_s"]
    assert dls["peak_joint_velocity_cmd_rad_s"] < 2 * fd["peak_joint_velocity_cmd_rad_s"]


def test_fig5_18_normal_force_holds_20_N_while_sliding_with_coulomb_friction(tmp_path):
    cfg = _config(sliding.SlidingConfig, "fig5_18")
    res = sliding.run(cfg, tmp_path)
    # docs: f_z 18.97 N before sliding, 19.36 +- 0.25 N while sliding, |f_x|/f_z = 0.257 (mu_k = 0.25), 0.22 m slid
    assert res["first_contact_s"] is not None and res["first_contact_s"] > cfg.force_on
    assert res["in_contact_fraction_after_first_contact"] == 1.0
    assert abs(res["sliding_fz_mean_N"] - cfg.target_force) < 1.5
    assert res["sliding_fz_std_N"] < 1.0
    # before sliding the pose target sits target_height above the surface: the z spring takes K_z h off f^d
    expected = cfg.target_force - cfg.controller["K"][2] * cfg.target_height
    assert abs(res["presliding_fz_mean_N"] - expected) < 0.3
    assert abs(res["friction_ratio_fx_over_fz"] - cfg.surface["mu_kinetic"]) < 0.03
    assert 0.15 < res["slide_distance_m"] < cfg.slide_distance


def test_fig5_19_displacement_under_a_push_is_F_over_K(tmp_path):
    cfg = _config(compliance.ComplianceConfig, "fig5_19")
    res = compliance.run(cfg, tmp_path)
    # docs: displacements 49.98, -49.82, 49.96 mm vs F/K = 50 mm
    assert [p["axis"] for p in res["pushes"]] == ["x", "y", "z"]
    for p, spec in zip(res["pushes"], cfg.pushes):
        axis = "xyz".index(p["axis"])
        expected = spec["force"][axis] / cfg.controller["K"][axis]
        assert p["expected_F_over_K_m"] == pytest.approx(expected)
        assert p["displacement_m"] == pytest.approx(expected, rel=0.01)
        assert p["displacement_std_m"] < 0.01 * abs(expected)


def test_stability_map_boundary_sits_at_the_linear_theory(tmp_path):
    # one rate, stiff surfaces where the loop gain a = K_P dt^2 Lambda^-1_zz k decides, a fine gain grid around the
    # theory's limit, and the tool starting just above the surface so that every gain touches within the run
    cfg = _config(stability_map.StabilityMapConfig, "stability_map", rates_hz=[125.0], stiffness_range=[3.0e4, 3.0e5],
                  n_stiffness=3, gain_range=[3.0e-3, 1.0], n_gains=16, duration=1.0, start_gap=1.0e-5,
                  settle_window=0.3)
    res = stability_map.run(cfg, tmp_path)
    r = res["125Hz"]
    gains = np.array(res["gains"])
    k = np.array(res["stiffness_N_per_m"])
    theory = np.array(r["theory_K_P"])
    classes = np.loadtxt(tmp_path / "classes.csv", delimiter=",", skiprows=1)[:, 2].reshape(len(gains), len(k))
    stable, unstable = res["classes"].index("stable"), res["classes"].index("unstable")
    # the analysis: an ideal servo gives a = 1 at the limit, the 20 Hz servo lowers it to 0.6-0.9
    a_max = theory * k * cfg.dt**2 * res["lambda_inv_zz_per_kg"]
    assert np.all((a_max > 0.5) & (a_max < 1.0))
    for s in range(len(k)):
        # spectral radius > 1 diverges; well inside the limit nothing does (low gains may still be settling)
        assert np.all(classes[gains > 1.05 * theory[s], s] == unstable), (k[s], classes[:, s])
        assert not np.any(classes[gains < 0.9 * theory[s], s] == unstable), (k[s], classes[:, s])
        near = (gains > 0.3 * theory[s]) & (gains < 0.9 * theory[s])
        assert near.any() and np.all(classes[near, s] == stable), (k[s], classes[:, s])
    # docs: simulated / theory 0.74-0.99 on the full map, whose gain grid step is 1.21x (here 1.47x)
    ratio = np.array(r["largest_stable_K_P"], dtype=float) / theory
    assert np.all((ratio > 0.6) & (ratio <= 1.0))
