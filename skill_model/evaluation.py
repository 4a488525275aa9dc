"""Vectorised closed-loop evaluation of a skill in the batched simulator (thesis section 5.1.2).

The skill's wrench ``f_h`` drives ``AssemblySim`` at its frame rate (100 Hz): every frame the policy sees
the pose ``x``, twist ``x_dot`` and the wrench applied in the previous frame, exactly as during
demonstration with the teach device. A rollout succeeds when ``sim.success()`` holds (goal distance
``||x|| <= 0.5 mm``, orientation within tolerance, stable) within the time limit; its time to success is
the first such frame, and its world is parked there (``AssemblySim.flag(..., "parked")``: frozen, no more
simulation; its status is reported as ``ok``).
Worlds the simulator flags unstable are failures, reported separately with their reason. One run to the
longest limit gives every shorter limit (12 s and 20 s in the thesis).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np
import torch
from tqdm import tqdm

from assembly_common.batch import clip_norm
from assembly_common.plotting import pyplot, save_figure
from warp_assembly.sim import AssemblySim
from warp_assembly.sim.status import Status, status_name
from warp_assembly.tasks.base import AssemblyTask

# the thesis' fixed start of Fig. 5.3 / 5.4 for the toy brick: behind and above the pocket, level
THESIS_FIXED_STARTS = {"toy_brick": (0.035, 0.0, 0.010, 1.0, 0.0, 0.0, 0.0)}
# a stream id mixed into the seed of held-out starts, so they never coincide with training starts
HELDOUT_STREAM = 0x5E1D
#: a live frame counts as let go when its force and torque are both below this fraction of the task's bounds
LET_GO_FRACTION = 0.01


class Policy(Protocol):
    """What :func:`evaluate` needs from a skill (``SkillPolicy`` satisfies it)."""

    num_worlds: int

    def reset(self, mask: torch.Tensor | None = None) -> None: ...

    def act(self, x: torch.Tensor, x_dot: torch.Tensor, f_h_prev: torch.Tensor) -> torch.Tensor: ...


@dataclass
class WrenchStats:
    """How hard and how jerkily a policy pushed: sums over each rollout's live frames (before success, stable).

    sum_sq: (n, 6) Σ f_h² of the applied (clipped) wrench [N², N² m²]; frames: (n,) live frames;
    change_sq: (n, 6) Σ (f_h(t) − f_h(t − dt))² over live instants ``dt`` apart; changes: (n,) their count;
    clipped: (n,) live frames whose force or torque the teach-device bound clipped;
    let_go: (n,) live frames with the hand off the device: force and torque both below :data:`LET_GO_FRACTION`
    of the task's bounds (a person's pause gives exactly zero, a pushing hand's tremor never comes this close);
    let_go_spells: (n,) how many runs of such frames began; frame_dt: s per frame.
    """

    sum_sq: np.ndarray
    frames: np.ndarray
    change_sq: np.ndarray
    changes: np.ndarray
    clipped: np.ndarray
    let_go: np.ndarray
    let_go_spells: np.ndarray
    dt: float
    frame_dt: float

    def summary(self) -> dict:
        """Pooled over the rollouts: RMS wrench and RMS change per ``dt`` per axis, the norms of their force and
        torque parts (N, N m; ``None`` without live frames), the fraction of live frames clipped and let go, and how
        long a let-go spell lasts on average (s; ``None`` without one)."""
        def rms(sq: np.ndarray, count: np.ndarray) -> np.ndarray | None:
            total = count.sum()
            return np.sqrt(sq.sum(0) / total) if total else None

        frames, spells = self.frames.sum(), self.let_go_spells.sum()
        out = {"dt_s": self.dt, "clipped_fraction": float(self.clipped.sum() / frames) if frames else None,
               "let_go_fraction": float(self.let_go.sum() / frames) if frames else None,
               "let_go_mean_s": float(self.let_go.sum() / spells * self.frame_dt) if spells else None}
        for name, per_axis in (("rms", rms(self.sum_sq, self.frames)), ("change_rms", rms(self.change_sq, self.changes))):
            out[name] = None if per_axis is None else [float(v) for v in per_axis]
            out[f"{name}_force_N"] = None if per_axis is None else float(np.linalg.norm(per_axis[:3]))
            out[f"{name}_torque_Nm"] = None if per_axis is None else float(np.linalg.norm(per_axis[3:]))
        return out


@dataclass
class EvalResult:
    """Outcome of ``n`` rollouts (numpy arrays, CPU).

    starts: (n, 7) start poses; time_to_success: (n,) s, ``inf`` where the goal was not reached;
    final_distance: ``{limit_s: (n,)}`` m goal distance at the limit (at success if earlier);
    unstable: (n,) bool worlds flagged by the simulator (failures); status: (n,) int final simulator status
    (``warp_assembly.sim.Status``); distance_curve: (T, n) m goal distance every ``curve_dt`` s up to the end of the
    rollout (frozen after success); trajectory: (T_rec, W, 7) poses of the first W rollouts every frame
    (``frame_dt`` s), for the Rerun recording; wall_s: wall-clock time of the closed loop; wrench: the applied
    wrench's size and change every ``curve_dt`` (:class:`WrenchStats`).
    """

    starts: np.ndarray
    time_to_success: np.ndarray
    final_distance: dict[float, np.ndarray]
    unstable: np.ndarray
    status: np.ndarray
    distance_curve: np.ndarray
    curve_dt: float
    trajectory: np.ndarray
    frame_dt: float
    wall_s: float
    wrench: WrenchStats
    limits: tuple[float, ...] = field(default=())

    @property
    def rollouts(self) -> int:
        return len(self.time_to_success)

    def success(self, limit_s: float) -> np.ndarray:
        """(n,) bool: reached the goal within ``limit_s`` s (one of ``limits``)."""
        self._check_limit(limit_s)
        return self.time_to_success <= limit_s + 1e-9

    def summary(self, limit_s: float) -> dict:
        """Success rate, time-to-success and final-distance statistics (mm) for one time limit."""
        ok = self.success(limit_s)
        d_mm = 1e3 * self.final_distance[limit_s]
        t = self.time_to_success[ok]
        return {
            "limit_s": float(limit_s),
            "rollouts": self.rollouts,
            "success_rate": float(ok.mean()),
            "successes": int(ok.sum()),
            "unstable": int(self.unstable.sum()),
            "median_time_s": float(np.median(t)) if len(t) else None,
            "mean_time_s": float(t.mean()) if len(t) else None,
            "final_distance_mm": {q: float(np.nanquantile(d_mm, p)) for q, p in
                                  (("min", 0.0), ("q1", 0.25), ("median", 0.5), ("q3", 0.75), ("max", 1.0))},
        }

    def rows(self) -> list[dict]:
        """One dict per rollout (for a CSV)."""
        out = []
        for i in range(self.rollouts):
            row = {"rollout": i, **{f"start_{k}": float(v) for k, v in zip(("x", "y", "z", "qw", "qx", "qy", "qz"), self.starts[i])},
                   "time_to_success_s": float(self.time_to_success[i]), "unstable": bool(self.unstable[i]),
                   "status": status_name(self.status[i])}
            for lim in self.limits:
                row[f"success_{lim:g}s"] = bool(self.success(lim)[i])
                row[f"final_distance_mm_{lim:g}s"] = float(1e3 * self.final_distance[lim][i])
            out.append(row)
        return out

    def _check_limit(self, limit_s: float) -> None:
        if limit_s not in self.final_distance:
            raise KeyError(f"no result for a {limit_s} s limit; evaluated limits: {sorted(self.final_distance)}")


def fixed_start(task: AssemblyTask) -> torch.Tensor:
    """(7,) the thesis' fixed start (Fig. 5.3) for the toy brick; elsewhere the sampler's nominal, level."""
    pose = THESIS_FIXED_STARTS.get(task.name, (*task.start.nominal, 1.0, 0.0, 0.0, 0.0))
    return torch.tensor(pose, dtype=torch.float32)


def heldout_starts(task: AssemblyTask, n: int, seed: int) -> torch.Tensor:
    """(n, 7) mixed-difficulty starts from the task's sampler, from a stream distinct from training's.

    The generator is seeded from ``(seed, HELDOUT_STREAM)`` through ``numpy.random.SeedSequence``, so the
    same ``seed`` as a recording run still gives other starts.
    """
    if n < 1:
        raise ValueError(f"need n >= 1 held-out starts, got {n}")
    g = torch.Generator().manual_seed(int(np.random.SeedSequence([int(seed), HELDOUT_STREAM]).generate_state(1)[0]))
    return task.sample_start_poses(n, g)


def evaluate(
    policy: Policy,
    task: AssemblyTask,
    starts: torch.Tensor,
    time_limit_s: float | Sequence[float] = (12.0, 20.0),
    device: str = "cpu",
    record_worlds: int = 0,
    curve_dt: float = 0.1,
    progress: bool = False,
    sim: AssemblySim | None = None,
    clip_wrench: bool = True,
) -> EvalResult:
    """Roll ``policy`` out from ``starts (n, 7)`` for ``max(time_limit_s)`` s of simulated time.

    Rollouts run ``policy.num_worlds`` at a time (the batch); the last batch is padded with copies of
    its first start whose results are dropped. ``time_limit_s``: one limit or several (s), all served by
    the one run. ``record_worlds``: keep every frame's pose of the first W rollouts (for Rerun).
    ``sim``: an existing simulator of ``policy.num_worlds`` worlds to reuse (built on ``device`` if None).
    Finished batches stop early once every world has succeeded or is unstable.
    ``clip_wrench``: bound the force and torque norms to ``task.force_limit`` / ``task.torque_limit``, as
    the teach device bounds a demonstrator's wrench (section 3.2.3); the policy sees the clipped wrench.
    """
    limits = tuple(sorted({float(t) for t in (time_limit_s if isinstance(time_limit_s, Sequence) else [time_limit_s])}))
    if not limits or limits[0] <= 0 or not all(math.isfinite(t) for t in limits):
        raise ValueError(f"time limits must be finite and > 0 s, got {time_limit_s}")
    starts = torch.as_tensor(starts)
    if starts.ndim != 2 or starts.shape[1] != 7 or len(starts) == 0:
        raise ValueError(f"starts must have shape (n, 7) with n >= 1, got {tuple(starts.shape)}")
    B = int(policy.num_worlds)
    if sim is None:
        sim = AssemblySim(task, B, device=device)
    elif sim.num_worlds != B:
        raise ValueError(f"sim has {sim.num_worlds} worlds, the policy {B}")
    dev = sim.device
    frame_dt = sim.params.frame_dt
    frames = int(round(limits[-1] / frame_dt))
    limit_frames = {lim: int(round(lim / frame_dt)) for lim in limits}
    curve_every = max(int(round(curve_dt / frame_dt)), 1)
    n = len(starts)
    tts = np.full(n, np.inf)
    final = {lim: np.zeros(n) for lim in limits}
    unstable = np.zeros(n, dtype=bool)
    status = np.zeros(n, dtype=np.int64)
    curve = np.zeros((frames // curve_every + 1, n))
    W = min(record_worlds, n)
    traj = np.zeros((frames + 1, W, 7), dtype=np.float32)
    # Σ f², live frames, Σ Δf², changes, clipped frames, let-go frames, let-go spells (counts broadcast over the axes)
    wrench_sums = np.zeros((7, n, 6))
    t0 = time.perf_counter()
    bar = tqdm(total=n, desc="rollouts", disable=not progress)
    for lo in range(0, n, B):
        hi = min(lo + B, n)
        batch = starts[lo:hi].to(dev, torch.float32)
        if hi - lo < B:
            batch = torch.cat([batch, batch[:1].expand(B - (hi - lo), 7)])
        state = sim.reset(batch)
        policy.reset()
        f_h = torch.zeros(B, 6, device=dev)
        done_frame = torch.full((B,), -1, dtype=torch.long, device=dev)  # first success frame
        sums = torch.zeros(7, B, 6, device=dev)
        was_let_go = torch.zeros(B, 1, dtype=torch.bool, device=dev)
        f_before = f_h  # the applied wrench at the last curve instant
        frozen_d = torch.zeros(B, device=dev)
        d_at = {}
        curves = [state.x[:, :3].norm(dim=1)]
        rec = [state.x[: max(W - lo, 0)]] if lo < W else None
        for k in range(1, frames + 1):
            f_h = policy.act(state.x, state.x_dot, f_h)
            # a world whose skill input was bad is frozen and counted unstable, the others run on
            # (policies without a per-world status, e.g. scripted ones, are taken as always fine)
            policy_status = getattr(policy, "status", None)
            if policy_status is not None:
                sim.flag(policy_status != 0, "nonfinite_input")
            done = done_frame >= 0
            f_h = torch.where(done[:, None], 0.0, f_h)
            live = (~done & (state.status == 0))[:, None]
            if clip_wrench:
                requested = f_h
                f_h = torch.cat([clip_norm(f_h[:, :3], task.force_limit), clip_norm(f_h[:, 3:], task.torque_limit)], 1)
                sums[4] += (live & (f_h != requested).any(dim=1, keepdim=True)).float()
            sums[0] += torch.where(live, f_h * f_h, 0.0)
            sums[1] += live.float()
            let_go = live & ((f_h[:, :3].norm(dim=1, keepdim=True) < LET_GO_FRACTION * task.force_limit)
                             & (f_h[:, 3:].norm(dim=1, keepdim=True) < LET_GO_FRACTION * task.torque_limit))
            sums[5] += let_go.float()
            sums[6] += (let_go & ~was_let_go).float()
            was_let_go = let_go
            if k % curve_every == 0:
                # from the second instant on: the first change is the ramp up from rest
                changed = live & (k > curve_every)
                sums[2] += torch.where(changed, (f_h - f_before) ** 2, 0.0)
                sums[3] += changed.float()
                f_before = f_h
            state = sim.step(f_h)
            d = state.x[:, :3].norm(dim=1)
            ok = sim.success() & ~done
            sim.flag(ok, "parked")  # a finished rollout costs no more simulation (its result is frozen anyway)
            done_frame = torch.where(ok, k, done_frame)
            frozen_d = torch.where(ok, d, frozen_d)
            done = done_frame >= 0
            d = torch.where(done, frozen_d, d)
            for lim, lf in limit_frames.items():
                if lf == k:
                    d_at[lim] = d
            if k % curve_every == 0:
                curves.append(d)
            if rec is not None:
                rec.append(state.x[: W - lo])
            # all worlds settled: fill the rest of the curve and stop; the check syncs, so only now and then
            if k % 50 == 0 and bool((done | (state.status != 0)).all()):
                for lim, lf in limit_frames.items():
                    d_at.setdefault(lim, d)
                curves.extend([d] * (frames // curve_every + 1 - len(curves)))
                if rec is not None:
                    rec.extend([state.x[: W - lo]] * (frames + 1 - len(rec)))
                break
        m = hi - lo
        df = done_frame[:m].cpu().numpy()
        tts[lo:hi] = np.where(df >= 0, df * frame_dt, np.inf)
        for lim in limits:
            final[lim][lo:hi] = d_at[lim][:m].cpu().numpy()
        st = state.status[:m].cpu().numpy()
        st = np.where(st == Status.PARKED, Status.OK, st)  # parked by this loop at success, not a failure
        status[lo:hi] = st
        unstable[lo:hi] = (st != 0) & (df < 0)
        curve[:, lo:hi] = torch.stack(curves)[:, :m].cpu().numpy()
        wrench_sums[:, lo:hi] = sums[:, :m].cpu().numpy()
        if rec is not None:
            traj[:, lo:min(hi, W)] = torch.stack(rec)[:, : min(hi, W) - lo].cpu().numpy()
        bar.update(m)
    bar.close()
    return EvalResult(starts=starts.cpu().numpy(), time_to_success=tts, final_distance=final, unstable=unstable,
                      status=status, distance_curve=curve, curve_dt=curve_every * frame_dt, trajectory=traj,
                      frame_dt=frame_dt, wall_s=time.perf_counter() - t0, limits=limits,
                      wrench=WrenchStats(wrench_sums[0], wrench_sums[1, :, 0], wrench_sums[2], wrench_sums[3, :, 0],
                                         wrench_sums[4, :, 0], wrench_sums[5, :, 0], wrench_sums[6, :, 0],
                                         curve_every * frame_dt, frame_dt))



def plot_boxplots(results: dict[str, EvalResult], limit_s: float, path: str, title: str = "") -> str:
    """Boxplots of the final goal distance (mm) per labelled result, success rate on top (Fig. 5.4-5.7 bottom).

    Written atomically to ``path`` (PNG). Returns the path.
    """
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(results) + 2), 4))
    draw_boxplots(ax, results, limit_s)
    ax.set_title(title or f"goal distance after {limit_s:g} s")
    fig.tight_layout()
    save_figure(fig, path, dpi=120, tight=False)
    return path


def plot_distance(result: EvalResult, path: str | Path, worlds: int = 64) -> Path:
    """Goal distance (mm) over time of the first ``worlds`` rollouts (Fig. 5.3), the 0.5 mm goal dashed; PNG."""
    plt = pyplot()
    t = np.arange(result.distance_curve.shape[0]) * result.curve_dt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, 1e3 * result.distance_curve[:, :worlds], lw=0.7, alpha=0.6)
    ax.axhline(0.5, color="g", lw=0.8, ls="--")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to goal [mm]")
    fig.tight_layout()
    return save_figure(fig, path, dpi=120, tight=False)


def draw_boxplots(ax, results: dict[str, EvalResult], limit_s: float) -> None:
    """Draw the final-distance boxplots (mm, outliers as +) with each success rate above its box on ``ax``."""
    labels = list(results)
    data = [1e3 * results[k].final_distance[limit_s] for k in labels]
    ax.boxplot(data, sym="+")
    ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30 if len(labels) > 4 else 0)
    ax.set_ylabel("distance to goal [mm]")
    ax.axhline(1e3 * 5e-4, color="g", lw=0.8, ls="--")
    top = max(float(np.nanmax(d)) for d in data) if data else 1.0
    for i, k in enumerate(labels):
        ax.text(i + 1, top * 1.05 + 0.1, f"{100 * results[k].success(limit_s).mean():.0f} %", ha="center", fontsize=8)
    ax.set_ylim(bottom=0.0, top=top * 1.15 + 0.3)
