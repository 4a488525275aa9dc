"""Batched trials of a skill controller on arm-held parts (thesis section 5.3).

A trial starts with the arm at rest holding the active part at a start pose (in O) and succeeds when the
held part's *true* pose reaches the goal (``sim_params.success_tolerance``, 0.5 mm, and
``success_angle``) within the time limit; its time to success is the first such 10 ms sample. A world the
simulator flags (non-finite, penetration, speed, coupling over-stretch) or whose controller input is
rejected (FDCC status) fails with that reason. The loop ends when every world has succeeded or failed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import torch
from tqdm import tqdm

from assembly_common.pose import quat_angle
from fdcc_batched.control.validate import Status
from skill_model.model import SkillModel
from warp_assembly.sim.status import Status as SimStatus
from warp_assembly.tasks.base import AssemblyTask

from .arm_loop import ArmLoop
from .controller import SkillController, SkillControllerConfig
from .plant import ArmHeldPlant, CellConfig

SAMPLE_DT = 0.01  # s: success checks and recorded frames


@dataclass
class TrialResult:
    """Outcome of ``n`` trials (numpy, CPU).

    Attributes:
        starts: ``(n, 7)`` start poses of A in O.
        time_to_success: ``(n,)`` s, ``inf`` where the goal was not reached.
        final_distance: ``(n,)`` m goal distance at success or at the end.
        failure: ``n`` strings, ``""`` or why the world was stopped (``plant:<status>``, ``controller:<status>``).
        distance_curve: ``(T, n)`` m goal distance every ``SAMPLE_DT`` s (frozen after success or failure).
        trace: the first ``W`` trials every ``SAMPLE_DT`` s: ``t`` ``(T,)``, ``x`` ``(T, W, 7)`` true pose of
            A in O, ``f_h`` ``(T, W, 6)`` commanded skill wrench (A_o), ``f`` ``(T, W, 6)`` sensor reading,
            ``q`` ``(T, W, dof)`` joint positions.
        time_limit: s; wall_s: wall-clock time; cycles: control cycles run (per world).
        skill_rate_hz / control_rate_hz: the two clocks.
    """

    starts: np.ndarray
    time_to_success: np.ndarray
    final_distance: np.ndarray
    failure: list
    distance_curve: np.ndarray
    trace: dict
    time_limit: float
    wall_s: float
    cycles: int
    skill_rate_hz: float
    control_rate_hz: float
    extra: dict = field(default_factory=dict)

    @property
    def trials(self) -> int:
        return len(self.time_to_success)

    def success(self, limit_s: float | None = None) -> np.ndarray:
        """``(n,)`` bool: reached the goal within ``limit_s`` (default: the time limit)."""
        limit = self.time_limit if limit_s is None else limit_s
        return self.time_to_success <= limit + 1e-9

    def summary(self) -> dict:
        ok = self.success()
        reasons: dict[str, int] = {}
        for r in self.failure:
            if r:
                reasons[r] = reasons.get(r, 0) + 1
        return {
            "trials": self.trials,
            "success_rate": float(ok.mean()),
            "median_time_s": float(np.median(self.time_to_success[ok])) if ok.any() else None,
            "time_quartiles_s": [float(v) for v in np.percentile(self.time_to_success[ok], [25, 50, 75])] if ok.any() else None,
            "median_final_distance_mm": float(1e3 * np.median(self.final_distance)),
            "failures": reasons,
            "arm_cycles_per_s": float(self.trials * self.cycles / self.wall_s) if self.wall_s > 0 else None,
        }


def run_trials(model: SkillModel, task: AssemblyTask, starts: torch.Tensor, cell: CellConfig = CellConfig(),
               config: SkillControllerConfig = SkillControllerConfig(), time_limit: float = 60.0, batch: int = 1000,
               device: str = "cpu", record_worlds: int = 8, threads: int | None = None,
               progress: bool = False) -> TrialResult:
    """Run one trial per start pose ``starts`` ``(n, 7)`` (A in O), ``batch`` arms at a time.

    Each batch gets its own seed (``config.seed + batch index``) for belief errors, sensor noise and the
    skill's sampling, so a run is reproducible and a batch's outcome does not depend on the others.
    """
    starts = torch.as_tensor(starts, dtype=torch.float32)
    if starts.ndim != 2 or starts.shape[1] != 7 or len(starts) == 0:
        raise ValueError(f"starts must have shape (n, 7), got {tuple(starts.shape)}")
    n = len(starts)
    B = min(int(batch), n)
    parts = []
    t0 = time.perf_counter()
    for b0 in range(0, n, B):
        chunk = starts[b0:b0 + B]
        m = len(chunk)
        if m < B:  # pad the last batch with copies; their results are dropped
            chunk = torch.cat([chunk, chunk[:1].expand(B - m, 7)])
        seed = int(config.seed) + b0 // B
        plant = ArmHeldPlant(task, replace(cell, sensor=replace(cell.sensor, seed=seed)), B, device=device,
                             threads=threads)
        ctl = SkillController(model, task, plant, replace(config, seed=seed))
        parts.append((_run_batch(plant, ctl, chunk, time_limit, record_worlds if b0 == 0 else 0, progress), m))
    wall = time.perf_counter() - t0
    res = [p for p, _ in parts]
    keep = [m for _, m in parts]
    T = max(r["curve"].shape[0] for r in res)
    curves = [np.concatenate([r["curve"], np.repeat(r["curve"][-1:], T - r["curve"].shape[0], 0)])[:, :m]
              for r, m in zip(res, keep)]
    return TrialResult(
        starts=starts.numpy(),
        time_to_success=np.concatenate([r["tts"][:m] for r, m in zip(res, keep)]),
        final_distance=np.concatenate([r["dist"][:m] for r, m in zip(res, keep)]),
        failure=sum((r["failure"][:m] for r, m in zip(res, keep)), []),
        distance_curve=np.concatenate(curves, axis=1),
        trace=res[0]["trace"],
        time_limit=float(time_limit),
        wall_s=wall,
        cycles=int(max(r["cycles"] for r in res)),
        skill_rate_hz=ctl.skill_rate_hz,
        control_rate_hz=plant.rate_hz,
        extra={"response_time_s": ctl.wrench.response_time, "tick_cycles": ctl.tick_cycles,
               "force_loop_gain": ctl.wrench.loop_gain},
    )


def _run_batch(plant: ArmHeldPlant, ctl: SkillController, starts: torch.Tensor, time_limit: float, record: int,
               progress: bool) -> dict:
    B = plant.num_worlds
    dev = plant.device
    q0 = plant.reset(starts.to(dev))
    ctl.reset(q0)
    prm = plant.sim.params
    every = max(int(round(SAMPLE_DT / plant.period)), 1)
    total = int(math.ceil(time_limit / plant.period - 1e-9))
    tts = torch.full((B,), math.inf, dtype=torch.float64, device=dev)
    dist = starts[:, :3].norm(dim=1).to(dev, torch.float64)
    failure = torch.zeros(B, dtype=torch.int64, device=dev)  # 0 ok, 1..: plant status, 100 + FDCC status
    done = torch.zeros(B, dtype=torch.bool, device=dev)
    curve, trace = [], {"t": [], "x": [], "f_h": [], "f": [], "q": []}
    W = min(record, B)
    bar = tqdm(total=total, disable=not progress, desc="skill controller", unit="cycle", leave=False)
    loop = ArmLoop(plant, ctl)
    k = 0
    while k < total:
        n = min(every - k % every, total - k)  # the cycles up to the next sample
        loop.run(n)
        k += n
        m = loop.measurement()
        # the first rejected controller input of a world is its failure, even between samples
        ctl_code = loop.rejected.to(torch.int64)
        s = plant.part_state()
        live = ~done
        d = s.x[:, :3].norm(dim=1).to(torch.float64)
        ok = (d <= prm.success_tolerance) & (quat_angle(s.x[:, 3:]) <= prm.success_angle) & (s.status == 0)
        failed = (s.status != SimStatus.OK) & (s.status != SimStatus.PARKED)
        new_ok = live & ok
        tts = torch.where(new_ok, torch.full_like(tts, k * plant.period), tts)
        new_fail = live & ~ok & (failed | (ctl_code != 0))
        failure = torch.where(new_fail & failed, s.status.to(torch.int64), failure)
        failure = torch.where(new_fail & ~failed, 100 + ctl_code, failure)
        dist = torch.where(live, d, dist)
        finished = new_ok | new_fail
        if bool(finished.any()):
            plant.sim.flag(finished, "parked")  # a finished trial costs no more simulation
        done = done | finished
        curve.append(dist.cpu().numpy().astype(np.float32))
        if W:
            trace["t"].append(k * plant.period)
            trace["x"].append(s.x[:W].cpu().numpy())
            trace["f_h"].append(ctl.f_h[:W].cpu().numpy())
            trace["f"].append(m.f[:W].cpu().numpy())
            trace["q"].append(m.q[:W].cpu().numpy())
        bar.update(n)
        if bool(done.all()):
            break
    bar.close()
    names = {**{int(s): f"plant:{s.label}" for s in SimStatus},
             **{100 + int(s): f"controller:{s.name.lower()}" for s in Status}}
    return {
        "tts": tts.cpu().numpy(),
        "dist": dist.cpu().numpy(),
        "failure": [names[int(c)] if c else "" for c in failure.cpu().tolist()],
        "curve": np.stack(curve),
        "trace": {key: np.asarray(v) for key, v in trace.items()},
        "cycles": k,
    }
