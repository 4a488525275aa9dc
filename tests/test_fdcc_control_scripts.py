"""Smoke runs of the control experiment scripts (Fig. 5.15-5.19): each writes results.json, a CSV and its PNG,
and a value each produced is checked against what the physics of its experiment says (one check per script,
computed here from the run's own config, ``.hydra/config.yaml``).

Smoke size is too short for some experiments' default timing (the pushes of Fig. 5.19 and the contact of Fig.
5.18 come after 1.5 s): those runs get overrides that bring one push / the contact into the smoke window.
"""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = {
    "exp_fig5_15_waypoints.py": ("fig5_15.png", "paths.csv"),
    "exp_fig5_16_tracking.py": ("fig5_16.png", "tracking.csv"),
    "exp_fig5_17_singularity.py": ("fig5_17.png", "joints.csv"),
    "exp_fig5_18_sliding.py": ("fig5_18.png", "forces.csv"),
    "exp_fig5_19_compliance.py": ("fig5_19.png", "compliance.csv"),
    "exp_stability_map.py": ("stability_map.png", "stability.csv", "classes.csv"),
}
OVERRIDES = {
    "exp_fig5_17_singularity.py": ["mappings=[fd,dls]"],
    "exp_fig5_18_sliding.py": ["force_on=0.0"],  # press from the start: contact within the 1.5 s
    # one push along -y whose hold phase (1 s after full force, until release) lies inside the 1.5 s
    "exp_fig5_19_compliance.py": ["pushes=[{force:[0.0,-30.0,0.0],times:[0.05,0.15,1.45,1.49]}]"],
}


def _columns(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _mobility(robot, gamma: float, q: list[float]) -> np.ndarray:
    """The virtual model's Cartesian mobility ``J H^-1 J^T`` (3x3 translational block, 1/kg) at ``q``."""
    from fdcc_batched.chain_model import ChainModel
    from fdcc_batched.virtual_model import VirtualModel

    _, J, H = ChainModel(robot, VirtualModel(gamma))(torch.tensor([q], dtype=torch.float64))
    return (J @ torch.linalg.solve(H, J.transpose(-1, -2)))[0, :3, :3].numpy()


def check_waypoints(res, out, cfg):
    """FD with end-effector dominance is goal-directed: from rest its first step points straight at the first
    corner (0, -h, -h) from the start, the JT mapping's does not; the reported first-leg deviation is the
    path's distance from that straight segment."""
    p = _columns(out / "paths.csv")
    h = cfg.square_side / 2
    aim = np.array([0.0, -1.0, -1.0]) / math.sqrt(2.0)
    angle = {}
    for name in ("fd", "jt"):
        path = np.stack([p[f"{name}_x"], p[f"{name}_y"], p[f"{name}_z"]], 1)
        step = path[1] - path[0]
        angle[name] = math.degrees(math.acos(float(step @ aim) / np.linalg.norm(step)))
        a, b = path[0], path[0] + h * math.sqrt(2.0) * aim
        leg = path[1:1 + res["steps_per_corner"]]
        s = np.clip((leg - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        dev = np.linalg.norm(leg - (a + s[:, None] * (b - a)), axis=1).max()
        assert res[name]["deviation_per_leg_m"][0] == pytest.approx(dev, rel=1e-6, abs=1e-9)
    assert angle["fd"] < 2.0 and angle["jt"] > 3 * angle["fd"], angle
    assert res["fd"]["deviation_per_leg_m"][0] < 0.2 * res["jt"]["deviation_per_leg_m"][0]


def check_tracking(res, out, cfg):
    """An IK tracker of a target moving ``v dt`` per step contracts the error by ``rho = (1 - k_p K dt^2 m^-1)^N``
    per step (``N`` internal iterations, ``m^-1`` the virtual model's mobility along the motion, y): its steady
    lag is ``rho v dt / (1 - rho)``. No fit: the mobility is the start pose's."""
    rms = [res[k]["rms_translation_m"] for k in sorted(res, key=lambda k: float(k.split("=")[1]))]
    assert all(a > b for a, b in zip(rms, rms[1:]))  # higher k_p tracks the moving target more closely
    from fdcc_batched.robot import load_robot

    m_inv = _mobility(load_robot(cfg.robot), cfg.gamma, list(cfg.q0))[1, 1]
    c = _columns(out / "tracking.csv")
    late = c["t"] >= 0.3  # transients of k_p >= 2 have decayed below 1 % by then
    v_dt = cfg.speed / cfg.sample_rate
    for k_p in (2.0, 5.0, 10.0, 20.0, 50.0):
        rho = (1.0 - k_p * cfg.K * cfg.dt**2 * m_inv) ** cfg.iterations
        want = rho * v_dt / (1.0 - rho)
        assert c[f"err_t_kp{k_p:g}"][late].mean() == pytest.approx(want, rel=0.03), k_p


def check_singularity(res, out, cfg):
    """Free force control with damping D: the controlled frame moves along the pull at F(t) / D (eq. 4.10 at
    steady state, a response time of a few cycles behind): by 1 s it has moved ``int F dt / D`` along +x and
    hardly sideways. The commanded joint path is rebuilt from joints.csv's velocities."""
    from fdcc_batched.plant import trapezoid
    from fdcc_batched.robot import load_robot

    robot = load_robot(cfg.robot)
    j = _columns(out / "joints.csv")
    pull = trapezoid(list(cfg.pull), *cfg.pull_times)
    t = j["t"]
    dt = 1.0 / cfg.rate_hz
    travel = sum(pull.force(s)[0] for s in t) * dt / cfg.controller.D[0]  # int F_x dt / D over the run
    assert travel > 0.03  # the pull ramps in during the smoke second: ~4 cm
    q0 = np.array(cfg.q0)
    x0 = robot.fk(torch.tensor(q0[None]))[0, :3, 3].numpy()
    for name in ("fd", "dls"):
        qd = np.stack([j[f"{name}_qd{i}"] for i in range(robot.dof)], 1)
        q = q0 + np.cumsum(qd, axis=0) * dt
        d = robot.fk(torch.tensor(q[-1:]))[0, :3, 3].numpy() - x0
        assert 0.85 * travel < d[0] <= travel, (name, d, travel)  # behind by the response time only
        assert np.abs(d[1:]).max() < 0.02 * d[0], (name, d)
        assert res[name]["max_reach_m"] == pytest.approx(j[f"{name}_reach"].max())


def check_sliding(res, out, cfg):
    """Pressed onto the surface with f^d and a pose target ``target_height`` above it, at rest the compliance law
    balances ``f = f^d - K_z (target_height - gap)`` (gap < 0: the tool is in); the surface and the structure in
    series give ``gap = -f / k`` with ``1/k = 1/k_surface + 1/k_series``."""
    assert res["first_contact_s"] is not None and 0.0 < res["first_contact_s"] < 1.1
    c = _columns(out / "forces.csv")
    rest = c["t"] > res["first_contact_s"] + 0.3
    assert rest.sum() >= 20
    fz, gap = c["fz"][rest].mean(), c["gap"][rest].mean()
    K_z = cfg.controller.K[2]
    assert fz == pytest.approx(cfg.target_force - K_z * (cfg.target_height - gap), abs=0.1)
    k = 1.0 / (1.0 / cfg.surface.stiffness + 1.0 / cfg.surface.series_stiffness)
    assert gap == pytest.approx(-fz / k, rel=0.02)


def check_compliance(res, out, cfg):
    """A held push F settles at ``F / K`` along its axis (eq. 4.1 with f_n = 0) and leaves the others alone;
    the sensor sees the person's force."""
    (push,) = res["pushes"]
    F, K = cfg.pushes[0].force[1], cfg.controller.K[1]
    assert push["axis"] == "y" and push["expected_F_over_K_m"] == pytest.approx(F / K)
    assert push["displacement_m"] == pytest.approx(F / K, rel=0.02)  # e^-5 of the D/K = 0.2 s transient left
    c = _columns(out / "compliance.csv")
    hold = (c["t"] > cfg.pushes[0].times[1] + 1.0) & (c["t"] < cfg.pushes[0].times[2])
    assert c["dy"][hold].mean() == pytest.approx(push["displacement_m"])
    assert max(abs(c["dx"][hold].mean()), abs(c["dz"][hold].mean())) < 0.02 * abs(F / K)
    assert c["fy"][hold].mean() == pytest.approx(F, abs=0.5) and abs(c["fx"][hold].mean()) < 0.5


def check_stability_map(res, out, cfg):
    """Below the gain that reaches the surface at all (``gap = N m^-1 K_P dt^2 f^d`` over the run's N cycles) no
    robot touches it; no gain above the linear theory's limit is stable and none below half of it unstable; for
    stiff contacts the limit falls as 1/k (the loop gain k K_P per cycle sets it)."""
    cls = _columns(out / "classes.csv")
    names = res["classes"]
    stiff = np.array(res["stiffness_N_per_m"])
    m_inv = res["lambda_inv_zz_per_kg"]
    for rate in (83.3, 100.0):
        r = res[f"{rate:g}Hz"]
        theory = np.array(r["theory_K_P"])
        assert theory[-1] * stiff[-1] == pytest.approx(theory[-2] * stiff[-2], rel=0.05)
        g, k, c = cls["gain"], cls["stiffness_N_per_m"], cls[f"class_{rate:g}Hz"]
        reach = cfg.start_gap / (round(0.3 * rate) * m_inv * cfg.dt**2 * cfg.target_force)
        no_contact = c == names.index("no_contact")
        assert no_contact[g < 0.5 * reach].all() and not no_contact[g > 1.5 * reach].any(), rate
        assert no_contact.any() and (~no_contact).any()
        limit = np.interp(np.log(k), np.log(stiff), theory)
        assert (g[c == names.index("stable")] <= limit[c == names.index("stable")]).all(), rate
        assert (g[c == names.index("unstable")] >= 0.5 * limit[c == names.index("unstable")]).all(), rate
        assert sum(r["class_counts"].values()) == res["robots_per_rate"] == len(g)


CHECKS = {
    "exp_fig5_15_waypoints.py": check_waypoints,
    "exp_fig5_16_tracking.py": check_tracking,
    "exp_fig5_17_singularity.py": check_singularity,
    "exp_fig5_18_sliding.py": check_sliding,
    "exp_fig5_19_compliance.py": check_compliance,
    "exp_stability_map.py": check_stability_map,
}


@pytest.mark.long
@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_experiment_script_smoke(script, tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / script), "smoke=true", f"hydra.run.dir={tmp_path}",
                           *OVERRIDES.get(script, [])], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads((tmp_path / "results.json").read_text())
    for name in SCRIPTS[script]:
        assert (tmp_path / name).stat().st_size > 0
    CHECKS[script](results, tmp_path, OmegaConf.load(tmp_path / ".hydra" / "config.yaml"))
