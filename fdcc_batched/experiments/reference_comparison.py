"""FDCC next to ``cartesian_controllers``: settling to static targets from random starts, one choice at a time.

Every variant is :func:`~fdcc_batched.control.reference_compliance_control` (the reference's
``CartesianComplianceController`` with its shipped gains) with some :class:`~fdcc_batched.control.ControllerConfig`
fields changed: one of the reference's choices replaced by the thesis' (virtual model, integration, velocity decay,
feedback, error clamp, internal step), or all of them (the thesis' Algorithm 1). Per robot, all variants start from
the same random joint configurations and settle to the same static target poses in free space, in closed loop with
the simulated arm (servo lag, one cycle of latency) at the robot's command rate. See docs/fdcc.md.
"""

from __future__ import annotations

import math
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_columns_csv, write_json

from ..control import FDCC, reference_compliance_control
from ..control.pose import pose_error
from ..plant import PlantConfig, ServoConfig, SimulatedArm
from ..plant.arm import CONTROL_RATES_HZ
from ..robot import load_robot

F64 = torch.float64


@dataclass
class ReferenceComparisonConfig:
    """``configs/control/compare_reference.yaml``.

    Attributes:
        seed: seed of the random starts and targets (one torch generator per robot) and of the bootstrap.
        robots: robot names; each runs at its :data:`~fdcc_batched.plant.arm.CONTROL_RATES_HZ` rate.
        starts: random starts per robot (the batch).
        joint_spread: target joints are the start's plus uniform ``[-s, s]`` (rad), clamped to the limits.
        start_margin: starts are drawn ``start_margin`` (rad) inside the limits, and within ``[-2.5, 2.5]``.
        duration: simulated time per run (s).
        position_tol / rotation_tol: "settled" = the arm's pose error stays below both (m, rad) to the end.
        variants: ``[{"name": str, "changes": {ControllerConfig field: value}}]`` applied to the reference preset.
        servo: :class:`~fdcc_batched.plant.ServoConfig` fields.
        bootstrap: resamples for the 95 % interval of the median settling time.
        smoke: 1 s runs (tests).
    """

    seed: int
    robots: list[str]
    starts: int
    joint_spread: float
    start_margin: float
    duration: float
    position_tol: float
    rotation_tol: float
    variants: list[dict[str, Any]]
    servo: dict[str, Any]
    bootstrap: int
    smoke: bool


def _starts_and_targets(robot, B: int, spread: float, margin: float, gen: torch.Generator):
    """``(q0, q_target)`` ``(B, n)``: starts inside the limits, targets a random joint offset away."""
    lo = torch.clamp(robot.lower, min=-2.5) + margin
    hi = torch.clamp(robot.upper, max=2.5) - margin
    q0 = lo + (hi - lo) * torch.rand(B, robot.dof, generator=gen, dtype=F64)
    qt = q0 + spread * (2 * torch.rand(B, robot.dof, generator=gen, dtype=F64) - 1)
    return q0, torch.minimum(torch.maximum(qt, robot.lower), robot.upper)


def _variant_config(changes: dict[str, Any]):
    # YAML gives lists; ControllerConfig takes tuples (and validates every field again)
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in changes.items()}
    return reference_compliance_control().with_(**kw)


def settle_run(robot, config, q0: torch.Tensor, q_target: torch.Tensor, rate_hz: float, duration: float,
               servo: ServoConfig) -> dict[str, np.ndarray]:
    """Closed loop from ``q0`` to the static target pose ``FK(q_target)`` (both ``(B, n)``), no contact.

    Returns:
        ``t`` ``(T,)`` s; ``position_error`` / ``rotation_error`` ``(T, B)`` of the arm's actual pose (m, rad);
        ``overshoot`` ``(B,)``: the farthest the tool got past the target along the initial position error (m);
        ``peak_joint_speed`` ``(B,)``: largest commanded joint step per control period (rad/s).
    """
    B = q0.shape[0]
    arm = SimulatedArm(robot, PlantConfig(rate_hz=rate_hz, servo=servo), q0)
    ctrl = FDCC(robot, config)
    x_d = ctrl.pose(q_target)
    z = torch.zeros(B, 6, dtype=F64)
    state = ctrl.initial_state(q0)
    steps = int(round(duration * rate_hz))
    e_pos, e_rot, e_lin = [], [], []
    q_prev = q0.clone()
    peak = torch.zeros(B, dtype=F64)
    for _ in range(steps):
        m = arm.measure()
        e = pose_error(x_d, m.T_B_E)
        e_lin.append(e[:, :3])
        e_pos.append(e[:, :3].norm(dim=-1))
        e_rot.append(e[:, 3:].norm(dim=-1))
        out = ctrl.step(state, x_d, z, z, m.q, m.q_dot, m.f)
        state = out.state
        peak = torch.maximum(peak, (out.q - q_prev).abs().max(dim=-1).values * rate_hz)
        q_prev = out.q
        arm.step(out.q)
    lin = torch.stack(e_lin)
    direction = lin[0] / lin[0].norm(dim=-1, keepdim=True).clamp(min=1e-12)
    # the error points from the tool to the target: past the target its projection on the start direction is < 0
    overshoot = (-(lin * direction).sum(-1)).clamp(min=0).max(dim=0).values
    return {"t": np.arange(steps) / rate_hz, "position_error": torch.stack(e_pos).numpy(),
            "rotation_error": torch.stack(e_rot).numpy(), "overshoot": overshoot.numpy(),
            "peak_joint_speed": peak.numpy()}


def settling_times(position_error: np.ndarray, rotation_error: np.ndarray, t: np.ndarray, position_tol: float,
                   rotation_tol: float) -> np.ndarray:
    """``(B,)`` time (s) after which both errors ``(T, B)`` stay below their tolerances; ``inf`` if never."""
    bad = (position_error >= position_tol) | (rotation_error >= rotation_tol)
    T = bad.shape[0]
    last_bad = np.where(bad.any(axis=0), T - 1 - np.argmax(bad[::-1], axis=0), -1)
    dt = t[1] - t[0] if len(t) > 1 else 0.0
    return np.where(last_bad < T - 1, t[0] + (last_bad + 1) * dt, np.inf)


def _summary(x: np.ndarray, rng: np.random.Generator, resamples: int) -> dict[str, Any]:
    """Median, its bootstrap 95 % interval, and the 2.5 / 97.5 % percentiles over starts; empirical quantiles (no
    interpolation, so a never-settled ``inf`` stays ``inf``), written as ``None``."""
    def q(v: np.ndarray, p: float, axis=None):
        return np.quantile(v, p, axis=axis, method="inverted_cdf")

    def finite(v) -> float | None:
        return float(v) if math.isfinite(v) else None

    boot = q(rng.choice(x, size=(resamples, len(x)), replace=True), 0.5, axis=1)
    return {"median": finite(q(x, 0.5)), "median_ci95": [finite(q(boot, 0.025)), finite(q(boot, 0.975))],
            "p2_5": finite(q(x, 0.025)), "p97_5": finite(q(x, 0.975))}


def run(cfg: ReferenceComparisonConfig, out_dir: str | Path) -> dict:
    """Run every variant on every robot; writes ``results.json``, ``settling.csv`` and ``compare_reference.png``.

    Returns:
        ``{"robots": {robot: {"rate_hz", "initial_position_error_m", "initial_rotation_error_rad",
        "variants": {name: {"changes", "settled_fraction", "settling_time_s", "final_position_error_m",
        "final_rotation_error_rad", "overshoot_m", "peak_joint_speed_rad_s"}}}}, "nominal": the reference gains'
        unit-mass axis rates (:func:`ideal_rates`, linear and angular), "code": git commit}``; each statistic is a
        :func:`_summary` over the starts (``None``: not settled within the run).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    duration = 1.0 if cfg.smoke else cfg.duration
    servo = ServoConfig(**cfg.servo)
    rng = np.random.default_rng(cfg.seed)
    configs = {v["name"]: _variant_config(v.get("changes", {})) for v in cfg.variants}
    ref = reference_compliance_control()
    results: dict[str, Any] = {"robots": {}, "code": _git_commit(), "nominal": {
        axis: ideal_rates(ref.K_P[i], ref.K[i], ref.K_D[i], ref.dt, ref.velocity_decay)
        for axis, i in (("linear", 0), ("angular", 3))}}
    curves: dict[str, np.ndarray] = {}
    jobs = [(r, name) for r in cfg.robots for name in configs]
    starts = {}
    for r in cfg.robots:
        robot = load_robot(r)
        gen = torch.Generator().manual_seed(cfg.seed)
        starts[r] = (robot, *_starts_and_targets(robot, cfg.starts, cfg.joint_spread, cfg.start_margin, gen))
    for r, name in tqdm(jobs, desc="compare_reference", leave=False):
        robot, q0, qt = starts[r]
        rate = CONTROL_RATES_HZ[r]
        log = settle_run(robot, configs[name], q0, qt, rate, duration, servo)
        ts = settling_times(log["position_error"], log["rotation_error"], log["t"], cfg.position_tol,
                            cfg.rotation_tol)
        entry = results["robots"].setdefault(r, {
            "rate_hz": rate, "initial_position_error_m": _summary(log["position_error"][0], rng, cfg.bootstrap),
            "initial_rotation_error_rad": _summary(log["rotation_error"][0], rng, cfg.bootstrap), "variants": {}})
        changes = next(v.get("changes", {}) for v in cfg.variants if v["name"] == name)
        # JSON has no infinity: an unbounded clamp is written as the string "inf"
        changes = {k: "inf" if isinstance(v, float) and math.isinf(v) else v for k, v in changes.items()}
        entry["variants"][name] = {
            "changes": changes, "settled_fraction": float(np.isfinite(ts).mean()),
            "settling_time_s": _summary(ts, rng, cfg.bootstrap),
            "final_position_error_m": _summary(log["position_error"][-1], rng, cfg.bootstrap),
            "final_rotation_error_rad": _summary(log["rotation_error"][-1], rng, cfg.bootstrap),
            "overshoot_m": _summary(log["overshoot"], rng, cfg.bootstrap),
            "peak_joint_speed_rad_s": _summary(log["peak_joint_speed"], rng, cfg.bootstrap)}
        curves[f"{r}/{name}/t"] = log["t"]
        curves[f"{r}/{name}/median_position_error_m"] = np.median(log["position_error"], axis=1)
        curves[f"{r}/{name}/settled_fraction"] = (ts[None, :] <= log["t"][:, None]).mean(axis=1)
    write_columns_csv(out / "settling.csv", _columns(curves))
    _plot(curves, cfg, out / "compare_reference.png")
    write_json(out / "results.json", results)
    return results


def _columns(curves: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """One CSV: runs at different rates have different lengths, so pad with NaN to the longest."""
    n = max(len(v) for v in curves.values())
    return {k: np.concatenate([v, np.full(n - len(v), np.nan)]) for k, v in curves.items()}


def _plot(curves: dict[str, np.ndarray], cfg: ReferenceComparisonConfig, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, len(cfg.robots), figsize=(5.2 * len(cfg.robots), 7.5), sharex=True, squeeze=False)
    names = [v["name"] for v in cfg.variants]
    colours = plt.get_cmap("tab10").colors
    # the first variant (the reference) in thick black; ten colours, then the same colours dashed
    styles = [dict(color="k", lw=2.4)] + [dict(color=colours[i % 10], lw=1.3, ls="-" if i < 10 else "--")
                                           for i in range(len(names) - 1)]
    for j, r in enumerate(cfg.robots):
        for style, name in zip(styles, names):
            t = curves[f"{r}/{name}/t"]
            axes[0, j].semilogy(t, np.maximum(curves[f"{r}/{name}/median_position_error_m"], 1e-7), label=name,
                                **style)
            axes[1, j].plot(t, curves[f"{r}/{name}/settled_fraction"], label=name, **style)
        axes[0, j].axhline(cfg.position_tol, color="k", lw=0.6, ls=":")
        axes[0, j].set(title=f"{r} ({CONTROL_RATES_HZ[r]:g} Hz, {cfg.starts} starts)",
                       ylabel="median position error [m]")
        axes[1, j].set(xlabel="t [s]", ylabel=f"settled (< {cfg.position_tol * 1e3:g} mm, {cfg.rotation_tol:g} rad)",
                       ylim=(-0.02, 1.02))
    axes[1, -1].legend(fontsize=7, loc="lower right")
    fig.suptitle("cartesian_controllers' compliance controller, one choice at a time replaced by the thesis'")
    fig.tight_layout()
    save_figure(fig, path, dpi=110, tight=False)


def _git_commit() -> str:
    """The checkout's commit, ``+dirty`` if tracked files differ (the figures belong to that code)."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "fdcc_batched"],
                               cwd=root, capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head or "unknown") + ("+dirty" if dirty else "")


def ideal_rates(K_P: float, K: float, K_D: float, dt: float, decay: float) -> dict[str, float]:
    """Decay rates (1/s of virtual time) of a unit-mass axis ``x_ddot = K_P K e - K_D K x_dot`` under the reference's
    velocity decay (``-ln(decay)/dt``), and the ``K_P`` that gives instantaneous integration (Table 4.2, per step
    ``e <- (1 - K_P K dt²) e``) the same rate: how the thesis variant's gains in the config were chosen."""
    beta = -math.log(decay) / dt + K_D * K
    omega = math.sqrt(K_P * K)
    zeta = beta / (2 * omega)
    rate = beta / 2 if zeta < 1 else omega * (zeta - math.sqrt(zeta * zeta - 1))
    return {"omega": omega, "zeta": zeta, "rate": rate, "K_P_instantaneous": rate / (K * dt)}
