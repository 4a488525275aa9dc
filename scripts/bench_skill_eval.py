"""Benchmark: world-frames per second of the closed-loop skill evaluation (thesis section 5.1.2).

    python scripts/bench_skill_eval.py [--worlds 1000] [--seconds 3] [--threads 2] [--window 26]

Measures, in one run, on the same task, shipped skill, held-out starts and settings (sampled, the checkpoint's
stride as hold, strength 2.0, the teach-device clip): ``evaluate`` with all ``--worlds`` worlds in one batch,
and the same ``evaluate`` one world at a time (a policy and simulator of one world, ``evaluate``'s own loop
over batches: what a per-environment Python loop costs; run on ``--loop-worlds`` of the starts and per
world). ``--seconds`` of simulated time, short enough that no batch ends early. Prints a per-stage breakdown
of the batched loop (skill ``act``, ``sim.step``, the rest: clip, statistics, bookkeeping) and, as the last
line, one JSON object {"task", "worlds", "world_frames_per_s", "loop_world_frames_per_s", "ratio_vs_loop",
"threads", "stages_ms_per_frame"}. With ``--window W`` the batched loop is also run with the skill on windows of
W predictions (:class:`skill_model.window_policy.WindowedSkillPolicy`, ``eval.window``) on the same starts, and
the JSON adds "window", "window_world_frames_per_s" and "window_cost_vs_carried" (carried rate / windowed rate).
Quote the median of repeats; this VM's speed varies with its load.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from skill_controller.config import shipped_checkpoint
from skill_model.checkpoint import load_skill_model
from skill_model.evaluation import evaluate, heldout_starts
from skill_model.policy import SkillPolicy
from skill_model.window_policy import WindowedSkillPolicy
from warp_assembly.sim import AssemblySim
from warp_assembly.tasks.library import make_task


class TimedPolicy:
    """Wraps a policy and adds the wall time of its ``act`` calls to ``seconds``."""

    def __init__(self, policy: SkillPolicy):
        self.policy, self.num_worlds, self.seconds = policy, policy.num_worlds, 0.0

    @property
    def status(self) -> torch.Tensor:
        return self.policy.status

    def reset(self, mask: torch.Tensor | None = None) -> None:
        self.policy.reset(mask)

    def act(self, x: torch.Tensor, x_dot: torch.Tensor, f_h_prev: torch.Tensor) -> torch.Tensor:
        t0 = time.perf_counter()
        out = self.policy.act(x, x_dot, f_h_prev)
        self.seconds += time.perf_counter() - t0
        return out


class TimedSim(AssemblySim):
    """The simulator, with the wall time of its ``step`` calls added to ``seconds``."""

    seconds = 0.0

    def step(self, f_h: torch.Tensor, *args, **kwargs):
        t0 = time.perf_counter()
        out = super().step(f_h, *args, **kwargs)
        self.seconds += time.perf_counter() - t0
        return out


def world_frames_per_s(model, task, starts: torch.Tensor, batch: int, seconds: float, strength: float,
                       stages: dict | None = None, window: int | None = None) -> float:
    """One ``evaluate`` of ``starts`` in batches of ``batch`` worlds for ``seconds`` s: simulated world-frames per
    wall-clock second. ``stages``: add the time of the skill's ``act`` and of ``sim.step`` (s) to it. ``window``:
    the skill on windows of that many predictions instead of its carried state."""
    kwargs = dict(hold=int(model.config.stride), strength=strength, seed=0)
    skill = SkillPolicy(model, batch, **kwargs) if window is None else WindowedSkillPolicy(model, batch, window, **kwargs)
    policy = TimedPolicy(skill)
    sim = TimedSim(task, batch, device="cpu")
    result = evaluate(policy, task, starts, seconds, sim=sim)
    frames = len(starts) * round(seconds / sim.params.frame_dt)
    if stages is not None:
        for key, dt in (("skill act", policy.seconds), ("sim.step", sim.seconds),
                        ("rest", result.wall_s - policy.seconds - sim.seconds)):
            stages[key] = stages.get(key, 0.0) + dt
    return frames / result.wall_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="toy_brick")
    ap.add_argument("--worlds", type=int, default=1000)
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated time per rollout [s]")
    ap.add_argument("--loop-worlds", type=int, default=4)
    ap.add_argument("--strength", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--window", type=int, default=None, help="also time the skill on windows of this many predictions")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    task = make_task(args.task)
    model = load_skill_model(shipped_checkpoint(args.task))
    starts = heldout_starts(task, args.worlds, seed=0)
    loop_starts = starts[: args.loop_worlds]
    world_frames_per_s(model, task, starts, args.worlds, 0.5, args.strength)  # warm-up: kernels loaded
    stages: dict = {}
    batched = [world_frames_per_s(model, task, starts, args.worlds, args.seconds, args.strength, stages)
               for _ in range(args.repeats)]
    loop = [world_frames_per_s(model, task, loop_starts, 1, args.seconds, args.strength) for _ in range(args.repeats)]
    rate, loop_rate = statistics.median(batched), statistics.median(loop)
    frames = args.worlds * round(args.seconds / task.sim_params.frame_dt) * args.repeats
    per_frame = {k: 1e3 * v * args.worlds / frames for k, v in stages.items()}
    print(f"{args.task}: {args.worlds} worlds batched {rate:,.0f} world-frames/s (median of {args.repeats}); one world "
          f"at a time {loop_rate:,.0f}; ratio {rate / loop_rate:.0f}x")
    print("ms per batched frame: " + ", ".join(f"{k} {v:.2f}" for k, v in per_frame.items()))
    print(f"500 rollouts x 20 s at 100 Hz take {500 * 2000 / rate:.0f} s at this rate (no early exits)")
    out = {"task": args.task, "worlds": args.worlds, "world_frames_per_s": rate, "loop_world_frames_per_s": loop_rate,
           "ratio_vs_loop": rate / loop_rate, "threads": args.threads, "stages_ms_per_frame": per_frame}
    if args.window is not None:
        windowed = statistics.median(world_frames_per_s(model, task, starts, args.worlds, args.seconds, args.strength,
                                                        window=args.window) for _ in range(args.repeats))
        print(f"on windows of {args.window} predictions: {windowed:,.0f} world-frames/s, {rate / windowed:.2f}x the "
              "carried state's time")
        out.update(window=args.window, window_world_frames_per_s=windowed, window_cost_vs_carried=rate / windowed)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
