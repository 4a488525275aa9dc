"""Figures and recordings of skill-controller trials: Fig. 5.22 / 5.24 kind traces, goal-distance curves,
success against the start offset, and a Rerun recording of arms, parts and wrench arrows."""

from __future__ import annotations

import math

import numpy as np
import rerun as rr
import torch

from assembly_common.plotting import pyplot, save_figure
from assembly_common.pose import quat_angle, quat_mul
from fdcc_batched.robot import load_robot
from warp_assembly.tasks.base import AssemblyTask
from warp_assembly.viz.rerun_log import ACTIVE_COLOR, PASSIVE_COLOR, world_offsets

from .plant import CellConfig, transform
from .trials import TrialResult

ARM_COLOR = (90, 140, 200, 255)
WRENCH_COLOR = (220, 40, 40, 255)


def plot_traces(result: TrialResult, path: str, worlds: int = 3) -> str:
    """Fig. 5.22 / 5.24 bottom: commanded skill wrench and the part's goal-relative pose over time."""
    plt = pyplot()
    tr = result.trace
    W = min(worlds, tr["x"].shape[1]) if tr["x"].size else 0
    fig, axes = plt.subplots(4, max(W, 1), figsize=(4.2 * max(W, 1), 8), sharex=True, squeeze=False)
    labels = [("f_h force [N]", "f_h", slice(0, 3), 1.0, ("f_x", "f_y", "f_z")),
              ("f_h torque [N m]", "f_h", slice(3, 6), 1.0, ("τ_x", "τ_y", "τ_z")),
              ("position in O [mm]", "x", slice(0, 3), 1e3, ("x", "y", "z"))]
    for w in range(W):
        end = result.time_to_success[w] if math.isfinite(result.time_to_success[w]) else result.time_limit
        keep = tr["t"] <= end + 1e-9
        t = tr["t"][keep]
        for row, (ylabel, key, sl, scale, names) in enumerate(labels):
            ax = axes[row, w]
            for j, name in zip(range(sl.start, sl.stop), names):
                ax.plot(t, scale * tr[key][keep, w, j], lw=0.8, label=name)
            ax.set_ylabel(ylabel)
            if w == 0:
                ax.legend(fontsize=7, loc="upper right")
        ang = np.degrees(quat_angle(torch.from_numpy(tr["x"][keep, w, 3:])).numpy())
        axes[3, w].plot(t, ang, lw=0.8, color="k")
        axes[3, w].set_ylabel("orientation error [deg]")
        axes[3, w].set_xlabel("time [s]")
        status = f"success at {end:.1f} s" if math.isfinite(result.time_to_success[w]) else (result.failure[w] or "timeout")
        axes[0, w].set_title(f"trial {w}: {status}", fontsize=9)
    fig.tight_layout()
    return str(save_figure(fig, path, dpi=110, tight=False))


def plot_distance(result: TrialResult, path: str, free_curve: np.ndarray | None = None,
                  free_dt: float = 0.01) -> str:
    """Goal distance of every trial over time (arm: colour; free part on the same starts: grey)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    t = np.arange(1, result.distance_curve.shape[0] + 1) * 0.01
    if free_curve is not None:
        tf = np.arange(free_curve.shape[0]) * free_dt
        ax.plot(tf, 1e3 * free_curve[:, :64], color="0.7", lw=0.5)
    ax.plot(t, 1e3 * result.distance_curve[:, :64], lw=0.6, alpha=0.8)
    ax.axhline(0.5, color="g", ls="--", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("goal distance [mm]")
    ok = result.success().mean()
    ax.set_title(f"{result.trials} arm trials: {100 * ok:.1f} % within {result.time_limit:g} s"
                 + (" (grey: free part)" if free_curve is not None else ""), fontsize=9)
    fig.tight_layout()
    return str(save_figure(fig, path, dpi=110, tight=False))


def plot_success_vs_offset(result: TrialResult, nominal: np.ndarray, path: str, bins: int = 5) -> dict:
    """Success rate against the start's offset from the ``nominal`` (7,) start: position and angle bins."""
    plt = pyplot()
    s = result.starts
    dp = np.linalg.norm(s[:, :3] - nominal[:3], axis=1)
    conj = torch.as_tensor(nominal[3:] * np.array([1.0, -1.0, -1.0, -1.0]), dtype=torch.float64)
    da = np.degrees(quat_angle(quat_mul(torch.as_tensor(s[:, 3:], dtype=torch.float64), conj.expand(len(s), 4))).numpy())
    ok = result.success()
    table = {}
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    for ax, v, name, unit, scale in ((axes[0], dp, "position offset", "mm", 1e3), (axes[1], da, "angle offset", "deg", 1.0)):
        edges = np.quantile(v, np.linspace(0, 1, bins + 1))
        centers, rates, counts = [], [], []
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = (v >= lo) & (v <= hi)
            if sel.any():
                centers.append(scale * 0.5 * (lo + hi))
                rates.append(float(ok[sel].mean()))
                counts.append(int(sel.sum()))
        ax.plot(centers, [100 * r for r in rates], "o-")
        ax.set_xlabel(f"{name} [{unit}]")
        ax.set_ylabel("success [%]")
        ax.set_ylim(0, 105)
        table[name] = {"bin_centers": centers, "success_rate": rates, "count": counts, "unit": unit}
    fig.tight_layout()
    save_figure(fig, path, dpi=110, tight=False)
    return table


def record_cells(path: str, task: AssemblyTask, cell: CellConfig, result: TrialResult, every: int = 5,
                 wrench_scale: float = 0.005) -> str:
    """Rerun recording (``.rrd``) of the traced trials: arm links, passive and active parts, the commanded
    force as an arrow at A (``wrench_scale`` m per N), each cell on a grid, at ``every`` x 10 ms."""
    tr = result.trace
    if tr["x"].size == 0:
        raise ValueError("the result holds no traced trials (record_worlds=0)")
    T, W = tr["x"].shape[:2]
    idx = np.arange(0, T, every)
    pitch = 1.6
    offsets = world_offsets(W, pitch)
    rec = rr.RecordingStream("skill_controller")
    rec.save(path)
    T_B_O = transform(cell.T_B_O).numpy()
    robot = load_robot(cell.robot)
    pm, am = task.passive.mesh, task.active.mesh
    q = torch.as_tensor(tr["q"][idx].reshape(-1, tr["q"].shape[-1]), dtype=torch.float64)
    kin = robot.kinematics(q)
    joints = torch.cat([torch.zeros_like(kin.p[:, :1]), kin.p, kin.T_B_E[:, None, :3, 3]], dim=1)
    joints = joints.cpu().numpy().reshape(len(idx), W, -1, 3)
    x = tr["x"][idx]
    R_B_O = T_B_O[:3, :3]
    for w in range(W):
        base = f"cells/trial_{w}"
        rec.log(base, rr.Transform3D(translation=offsets[w]), static=True)
        rec.log(f"{base}/O", rr.Transform3D(translation=T_B_O[:3, 3], mat3x3=R_B_O), static=True)
        rec.log(f"{base}/O/passive", rr.Mesh3D(vertex_positions=pm.vertices, triangle_indices=pm.faces,
                                              albedo_factor=PASSIVE_COLOR), static=True)
        rec.log(f"{base}/O/active/mesh", rr.Mesh3D(vertex_positions=am.vertices, triangle_indices=am.faces,
                                                  albedo_factor=ACTIVE_COLOR), static=True)
        times = tr["t"][idx]
        rec.send_columns(f"{base}/O/active", indexes=[rr.TimeColumn("sim_time", duration=times)],
                         columns=rr.Transform3D.columns(translation=x[:, w, :3], quaternion=x[:, w, [4, 5, 6, 3]]))
        for i, t in enumerate(times):
            rec.set_time("sim_time", duration=float(t))
            rec.log(f"{base}/arm", rr.LineStrips3D([joints[i, w]], colors=[ARM_COLOR], radii=[0.02]))
            f = tr["f_h"][idx[i], w, :3]
            rec.log(f"{base}/O/force", rr.Arrows3D(origins=[x[i, w, :3]], vectors=[f * wrench_scale],
                                                   colors=[WRENCH_COLOR]))
    rec.flush()
    return path
