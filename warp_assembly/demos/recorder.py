"""Batched recording of demonstrations: ``B`` worlds run human-like operators until enough succeed.

Every world runs one trial at a time from the task's random challenging start poses (section 3.2.3,
"Skill Extraction"). Each frame at 100 Hz records ``(x, x_dot, f_h, t)``; a trial ends a few frames after
success, or at the time limit, or when the simulator flags the world unstable. Only successful trials
are kept (as in the thesis); a finished world is refilled at once with a new trial by another (or the
same) operator of the session, so the batch stays full.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from assembly_common.pose import quat_angle
from warp_assembly.demos.dataset import Demo
from warp_assembly.demos.demonstrator import MODES, DemonstratorConfig, HumanLikeDemonstrator
from warp_assembly.demos.operators import OperatorFamily, sample_operators
from warp_assembly.demos.plans import IntentPlan, plan_for_task
from warp_assembly.demos.teach_device import TeachDeviceModel
from warp_assembly.sim import AssemblySim
from warp_assembly.tasks.base import AssemblyTask


@dataclass
class RecordConfig:
    """Settings of a recording session.

    ``num_demos``: successful demonstrations to keep; ``num_worlds``: B; ``num_operators``: people in the
    session; ``max_duration_s``: time limit of a trial; ``settle_frames``: frames recorded after success
    (the part must still be assembled on the last one); ``seed``: the one seed everything derives from.

    ``drain``: once enough trials have succeeded, start no new ones, let the trials in progress finish and keep
    the first ``num_demos`` successes in order of trial. Without it the session stops the moment it has enough,
    which cuts off the long trials still running — the late trials kept are biased short, and so are the
    durations (a person recording one trial after another loses none). ``False`` reproduces the datasets
    recorded before 2026-12-17.

    ``session_experience``: trial ``j`` (of person ``j mod num_operators``) comes after that person's ``j //
    num_operators`` earlier trials, however many worlds run at once. ``False`` reproduces the datasets recorded
    before this was fixed (2026-12-17): every trial of a batch saw its person's count *before* the batch, so the
    first ``num_worlds`` trials were all novices.
    """

    num_demos: int = 64
    num_worlds: int = 64
    num_operators: int = 12
    max_duration_s: float = 60.0
    settle_frames: int = 10
    seed: int = 0
    drain: bool = True
    session_experience: bool = True
    progress: bool = True
    family: OperatorFamily = field(default_factory=OperatorFamily)
    demonstrator: DemonstratorConfig = field(default_factory=DemonstratorConfig)

    def session_key(self, task: AssemblyTask) -> str:
        """A name for the demonstrations this session records of ``task``: a hash of the task's name and
        simulator parameters and of every setting but ``progress``. Each recorded demo carries it
        (``meta["session"]``), so that a relaunch knows which stored demos are its own
        (:mod:`warp_assembly.demos.resume`)."""
        settings = {k: v for k, v in asdict(self).items() if k != "progress"}
        text = json.dumps({"task": task.name, "sim_params": task.sim_params.to_dict(), "record": settings},
                          sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def __post_init__(self) -> None:
        if self.num_demos < 1 or self.num_worlds < 1 or self.num_operators < 1:
            raise ValueError(f"num_demos, num_worlds and num_operators must be >= 1, got {self.num_demos}, "
                             f"{self.num_worlds}, {self.num_operators}")
        if not self.max_duration_s > 0 or self.settle_frames < 0:
            raise ValueError(f"max_duration_s > 0 and settle_frames >= 0 expected, got {self.max_duration_s}, {self.settle_frames}")


@dataclass
class RecordStats:
    """What a session produced: counts, wall time and the durations [s] of the kept demonstrations."""

    trials: int
    successes: int
    timeouts: int
    unstable: int
    frames_simulated: int
    wall_s: float
    durations: np.ndarray

    def summary(self) -> dict:
        """JSON-ready figures: demos/min, success ratio of trials, duration quartiles [s], env-frames/s."""
        q = np.quantile(self.durations, [0.25, 0.5, 0.75]).tolist() if len(self.durations) else [float("nan")] * 3
        finished = max(self.successes + self.timeouts + self.unstable, 1)
        return {
            "demos": int(len(self.durations)), "trials_finished": int(finished), "trials_started": int(self.trials),
            "success_ratio": self.successes / finished, "timeouts": int(self.timeouts), "unstable": int(self.unstable),
            "wall_s": self.wall_s, "demos_per_min": 60.0 * len(self.durations) / max(self.wall_s, 1e-9),
            "env_frames_per_s": self.frames_simulated / max(self.wall_s, 1e-9),
            "duration_quartiles_s": q, "duration_mean_s": float(np.mean(self.durations)) if len(self.durations) else float("nan"),
        }  # fmt: skip


class _StartPool:
    """Start poses drawn from the task's sampler in chunks (the sampler is costly per call)."""

    def __init__(self, task: AssemblyTask, generator: torch.Generator, chunk: int):
        self.task, self.g, self.chunk = task, generator, max(chunk, 16)
        self.pool = torch.zeros(0, 7)

    def take(self, n: int) -> torch.Tensor:
        while len(self.pool) < n:
            self.pool = torch.cat([self.pool, self.task.sample_start_poses(self.chunk, self.g)])
        out, self.pool = self.pool[:n], self.pool[n:]
        return out


def record_demos(task: AssemblyTask, cfg: RecordConfig, device: str = "cpu", plan: IntentPlan | None = None,
                 sim: AssemblySim | None = None,
                 on_demos: Callable[[list[Demo]], None] | None = None) -> tuple[list[Demo], RecordStats]:
    """Record ``cfg.num_demos`` successful demonstrations of ``task``.

    Args:
        task: the assembly task.
        cfg: session settings.
        device: simulator and demonstrator device.
        plan: the operators' intent plan (default :func:`plan_for_task`).
        sim: an existing simulator of ``cfg.num_worlds`` worlds (default: a new one).
        on_demos: called with each batch of newly finished successful demos (e.g. to append to a file).

    Returns:
        The demonstrations in order of completion (each ``Demo`` has ``T`` frames: ``x`` (T, 7),
        ``x_dot`` (T, 6), ``f_h`` (T, 6), ``t`` (T,); frame ``t`` holds the state before the step under
        ``f_h[t]``, the last frame the final state with zero wrench) and the session's statistics.
    """
    B = cfg.num_worlds
    sim = sim if sim is not None else AssemblySim(task, B, device=device)
    if sim.num_worlds != B:
        raise ValueError(f"sim has {sim.num_worlds} worlds but cfg.num_worlds = {B}")
    dev = torch.device(sim.device)
    plan = plan if plan is not None else plan_for_task(task)
    g_start = torch.Generator().manual_seed(cfg.seed)
    g_ops = torch.Generator(device=dev).manual_seed(cfg.seed + 1)
    g_act = torch.Generator(device=dev).manual_seed(cfg.seed + 2)
    model = TeachDeviceModel.from_bounds(task.force_limit, task.torque_limit, device=dev)
    # the device's bound, stored with every demo: the scale of normalised actions (dataset.normalise_actions)
    action_scale = model.bound.cpu().numpy().astype(np.float64)
    people = sample_operators(cfg.family, cfg.num_operators,
                              (len(plan.wiggle_axes), len(plan.tilt_axes), len(plan.press_dirs)), g_ops, dev)
    demo_cfg = DemonstratorConfig(**{**cfg.demonstrator.__dict__, "frame_dt": sim.params.frame_dt})
    agent = HumanLikeDemonstrator(plan, model, B, g_act, demo_cfg, device=dev)
    starts = _StartPool(task, g_start, chunk=B)
    p = sim.params
    max_frames = int(round(cfg.max_duration_s / p.frame_dt))
    T = max_frames + cfg.settle_frames + 1
    buf = torch.zeros(B, T, 19, device=dev)  # x (7) | x_dot (6) | f_h (6) per frame
    k = torch.zeros(B, dtype=torch.long, device=dev)
    settle = torch.full((B,), -1, dtype=torch.long, device=dev)
    operator_of = torch.zeros(B, dtype=torch.long, device=dev)
    trial_of = torch.zeros(B, dtype=torch.long, device=dev)
    trials_per_op = torch.zeros(cfg.num_operators, dtype=torch.long, device=dev)
    start_of = torch.zeros(B, 7, device=dev)
    sim_meta = p.to_dict()
    session = cfg.session_key(task)
    ar = torch.arange(B, device=dev)
    n_trials = 0

    def begin(worlds: torch.Tensor) -> None:
        nonlocal n_trials
        n = len(worlds)
        x0 = starts.take(n).to(dev)
        sim.reset(x0, worlds=worlds)
        # people take turns at the device: trial j goes to operator j mod N
        ops = (torch.arange(n, device=dev) + n_trials) % cfg.num_operators
        operator_of[worlds] = ops
        trial_of[worlds] = torch.arange(n, device=dev) + n_trials
        if cfg.session_experience:
            experience = trial_of[worlds] // cfg.num_operators
        else:
            experience = trials_per_op[ops].clone()
            trials_per_op.index_add_(0, ops, torch.ones_like(ops))
        agent.begin(worlds, x0, people.take(ops), experience)
        start_of[worlds] = x0
        k[worlds] = 0
        settle[worlds] = -1
        n_trials += n

    begin(ar)
    state = sim.state()
    demos: list[Demo] = []
    held: list[Demo] = []  # drain: successes waiting for every earlier trial to end
    active = torch.ones(B, dtype=torch.bool, device=dev)  # drain: worlds still running a trial
    successes = timeouts = unstable = frames = 0
    t0 = time.perf_counter()
    bar = tqdm(total=cfg.num_demos, desc=f"demos {task.name}", unit="demo", disable=not cfg.progress)
    while len(demos) < cfg.num_demos:
        f_h = agent.act(state.x, state.x_dot)
        buf[ar, k] = torch.cat([state.x, state.x_dot, f_h], 1)
        state = sim.step(f_h)
        frames += B
        k += active  # an idle world (drain) keeps its slot
        ok = ((state.x[:, :3].norm(dim=1) <= p.success_tolerance) & (quat_angle(state.x[:, 3:]) <= p.success_angle)
              & (state.status == 0))
        settle = torch.where(ok & (settle < 0), cfg.settle_frames, settle)
        settle = torch.where(settle > 0, settle - 1, settle)
        won = (settle == 0) & ok
        lost = (settle == 0) & ~ok
        bad = state.status != 0
        late = (k >= max_frames) & ~won & (settle < 0)
        won, lost, bad, late = won & active, lost & active, bad & active, late & active
        end = won | lost | bad | late
        if not bool(end.any()):
            continue
        buf[ar[end], k[end]] = torch.cat([state.x, state.x_dot, torch.zeros_like(f_h)], 1)[end]
        new = _collect(won, buf, k, start_of, operator_of, trial_of, agent, people, task.name, cfg.seed, session,
                       sim_meta, p.frame_dt, B if cfg.drain else cfg.num_demos - len(demos), action_scale)
        successes += int(won.sum())
        timeouts += int((late | lost).sum())
        unstable += int((bad & ~won).sum())
        if len(demos) + len(held) + len(new) < cfg.num_demos:
            begin(ar[end])
            state = sim.state()
        else:
            active[end] = False
        if cfg.drain:  # release, in order of trial, the successes no running trial can precede
            held += new
            oldest = int(trial_of[active].min()) if bool(active.any()) else n_trials
            held.sort(key=lambda d: d.meta["trial"])
            ready = [d for d in held if d.meta["trial"] < oldest][: cfg.num_demos - len(demos)]
            held = held[len(ready):] if len(demos) + len(ready) < cfg.num_demos else []
            new = ready
        demos += new
        if new and on_demos is not None:
            on_demos(new)
        bar.update(len(new))
    bar.close()
    stats = RecordStats(trials=n_trials, successes=successes, timeouts=timeouts, unstable=unstable,
                        frames_simulated=frames, wall_s=time.perf_counter() - t0,
                        durations=np.array([d.meta["duration_s"] for d in demos]))
    return demos, stats


def _collect(won, buf, k, start_of, operator_of, trial_of, agent, people, task_name, seed, session, sim_meta,
             frame_dt, room, action_scale) -> list[Demo]:
    """Successful trials of this frame as ``Demo`` objects (one copy to the host per finished demo)."""
    idx = won.nonzero()[:, 0][:room]
    if len(idx) == 0:
        return []
    lengths = (k[idx] + 1).tolist()
    rows = buf[idx].cpu().numpy()
    ops = operator_of[idx].tolist()
    trials = trial_of[idx].tolist()
    starts = start_of[idx].cpu().numpy().astype(np.float64)
    used = agent.strategies_used[idx].cpu().numpy()
    exp = agent.experience[idx].tolist()
    out = []
    for j, n in enumerate(lengths):
        r = rows[j, :n]
        out.append(Demo(
            x=r[:, :7].copy(), x_dot=r[:, 7:13].copy(), f_h=r[:, 13:19].copy(),
            t=np.arange(n, dtype=np.float64) * frame_dt,
            meta={"task": task_name, "start_pose": starts[j], "seed": int(seed), "success": True,
                  "duration_s": (n - 1) * frame_dt, "sim_params": sim_meta, "action_scale": action_scale,
                  "operator": {"id": int(ops[j]), "experience": float(exp[j]), **people.row(ops[j])},
                  "trial": int(trials[j]), "session": session, "strategies": {m: int(c) for m, c in zip(MODES[1:], used[j, 1:])}},
        ))  # fmt: skip
    return out
