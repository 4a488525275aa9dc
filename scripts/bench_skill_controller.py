"""Benchmark: arm-cycles per second of the skill-controller loop (skill + FDCC + servos + held-part contact).

    python scripts/bench_skill_controller.py [--arms 1000] [--cycles 500] [--threads 2]

Measures, in one run and on the same task, starts and shipped skill: the batched loop at ``--arms`` arms, and
the same loop one arm at a time (a Python loop over single-arm plants, the reference; run on a few arms and
per arm). Prints the per-stage breakdown (servos + kinematics, held-part simulation, FDCC, skill) and, as the
last line, one JSON object {"task", "arms", "arm_cycles_per_s", "loop_arm_cycles_per_s", "ratio_vs_loop",
"threads", "stages_ms_per_cycle"}. Contact is live: the starts are the task's held-out starts, 0.1 s into a
rollout the parts touch. Quote the median of repeated runs; the VM's speed varies.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from skill_controller import ArmHeldPlant, CellConfig
from skill_controller.config import shipped_checkpoint
from skill_controller.controller import SkillController, SkillControllerConfig
from skill_model.checkpoint import load_skill_model
from skill_model.evaluation import heldout_starts
from warp_assembly.tasks.library import make_task


def make_loop(task, model, starts, threads):
    plant = ArmHeldPlant(task, CellConfig(), len(starts), threads=threads)
    ctl = SkillController(model, task, plant, SkillControllerConfig(intensity=2.0))
    ctl.reset(plant.reset(starts))
    return plant, ctl


def timed_cycles(plant, ctl, cycles: int, stages: dict | None = None) -> float:
    t0 = time.perf_counter()
    for _ in range(cycles):
        a = time.perf_counter()
        m = plant.measure()
        b = time.perf_counter()
        q = ctl.step(m)
        c = time.perf_counter()
        plant.servo_and_kinematics(q)
        d = time.perf_counter()
        plant.simulate()
        e = time.perf_counter()
        if stages is not None:
            for key, dt in (("measure", b - a), ("skill+fdcc", c - b), ("servo+fk+target", d - c), ("held-part sim", e - d)):
                stages[key] = stages.get(key, 0.0) + dt
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="toy_brick")
    ap.add_argument("--arms", type=int, default=1000)
    ap.add_argument("--cycles", type=int, default=500)
    ap.add_argument("--loop-arms", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    task = make_task(args.task)
    model = load_skill_model(shipped_checkpoint(args.task))
    starts = heldout_starts(task, args.arms, seed=0)
    plant, ctl = make_loop(task, model, starts, args.threads)
    timed_cycles(plant, ctl, 50)  # warm-up: kernels loaded, first contacts made
    stages: dict = {}
    batched = [args.arms * args.cycles / timed_cycles(plant, ctl, args.cycles, stages) for _ in range(args.repeats)]
    touching = float((plant.part_state().contacts > 0).float().mean())
    loops = []
    singles = [make_loop(task, model, starts[i:i + 1], 1) for i in range(args.loop_arms)]
    for p, c in singles:
        timed_cycles(p, c, 50)
    n_loop = max(args.cycles // 5, 20)
    for _ in range(args.repeats):
        t = sum(timed_cycles(p, c, n_loop) for p, c in singles)
        loops.append(args.loop_arms * n_loop / t)
    rate, loop_rate = statistics.median(batched), statistics.median(loops)
    per_cycle = {k: 1e3 * v / (args.cycles * args.repeats) for k, v in stages.items()}
    print(f"{args.task}: {args.arms} arms batched {rate:,.0f} arm-cycles/s (median of {args.repeats}); one arm at a time "
          f"{loop_rate:,.0f}; {100 * touching:.0f} % of parts in contact")
    print("ms per batched cycle: " + ", ".join(f"{k} {v:.2f}" for k, v in per_cycle.items()))
    print(f"1000 trials x 60 s at 500 Hz would take {1000 * 30000 / rate / 60:.1f} min at this rate (no early exits)")
    print(json.dumps({"task": args.task, "arms": args.arms, "arm_cycles_per_s": rate, "loop_arm_cycles_per_s": loop_rate,
                      "ratio_vs_loop": rate / loop_rate, "threads": args.threads, "contact_fraction": touching,
                      "stages_ms_per_cycle": per_cycle}))


if __name__ == "__main__":
    main()
