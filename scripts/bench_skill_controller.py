"""Benchmark: arm-cycles per second of the skill-controller loop (skill + FDCC + servos + held-part contact).

    python scripts/bench_skill_controller.py [--arms 1000] [--cycles 500] [--threads 2] [--torch-threads 1]

Measures, in one run and on the same task, starts and shipped skill: the fused arm loop
(:class:`~skill_controller.arm_loop.ArmLoop`, one Warp launch per thread and skill tick) at ``--arms`` arms, and
two references: the same batch driven step by step (``plant.measure()``, ``ctl.step``, ``plant.step``: the path
before the fused loop, bit for bit the same trajectories, so both do the same contact work) and the step-by-step
loop one arm at a time (a Python loop over single-arm plants, run on a few arms and per arm). The fused and the
step-by-step batch alternate, repeat by repeat, so a change of the machine's load hits both.

Prints the split of either batched loop: wall ms per cycle by stage, and for the fused loop CPU µs per
arm-cycle (process time, all threads): its kernel, the skill's ticks and the sensor noise draws, and within the
kernel FDCC and the held-part contact as their own launches cost in the step-by-step run (the same work on the
same trajectories), the plant stages being the rest. The last line is one JSON object {"task", "arms",
"arm_cycles_per_s", "stepwise_arm_cycles_per_s", "loop_arm_cycles_per_s", "ratio_vs_stepwise", "ratio_vs_loop",
"threads", "torch_threads", "contact_fraction", "load_average", "stages_ms_per_cycle", "cpu_us_per_arm_cycle",
"stepwise_stages_ms_per_cycle"}. Contact is live: the starts are the task's held-out starts, 0.1 s into a rollout
the parts touch. Quote the median of repeated runs, with the load; the VM's speed varies.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import torch

from skill_controller import ArmHeldPlant, CellConfig
from skill_controller.arm_loop import ArmLoop
from skill_controller.config import shipped_checkpoint
from skill_controller.controller import SkillController, SkillControllerConfig
from skill_model.checkpoint import load_skill_model
from skill_model.evaluation import heldout_starts
from warp_assembly.tasks.library import make_task


class Clock:
    """Wall and process time spent inside wrapped calls, by name."""

    def __init__(self):
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            a, c = time.perf_counter(), time.process_time()
            out = fn(*args, **kwargs)
            self.wall[name] = self.wall.get(name, 0.0) + time.perf_counter() - a
            self.cpu[name] = self.cpu.get(name, 0.0) + time.process_time() - c
            return out

        return timed


def make_loop(task, model, starts, threads):
    plant = ArmHeldPlant(task, CellConfig(), len(starts), threads=threads)
    ctl = SkillController(model, task, plant, SkillControllerConfig(intensity=2.0))
    ctl.reset(plant.reset(starts))
    return plant, ctl


def stepwise_cycles(plant, ctl, cycles: int, stages: dict | None = None) -> float:
    """Wall time of ``cycles`` step-by-step cycles; ``stages`` accumulates it by stage."""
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
            for key, dt in (("measure", b - a), ("skill+fdcc", c - b), ("servo+fk+target", d - c),
                            ("held-part sim", e - d)):
                stages[key] = stages.get(key, 0.0) + dt
    return time.perf_counter() - t0


def fused_cycles(loop: ArmLoop, cycles: int) -> float:
    t0 = time.perf_counter()
    loop.run(cycles)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="toy_brick")
    ap.add_argument("--arms", type=int, default=1000)
    ap.add_argument("--cycles", type=int, default=500)
    ap.add_argument("--loop-arms", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2, help="CPU threads of the simulator and the fused loop")
    ap.add_argument("--torch-threads", type=int, default=1,
                    help="torch's threads (the skill's tick): its ops at 1000 arms are too small to gain from more, "
                         "and on a shared machine their thread barriers stall (a tick took 100+ ms at 2 threads)")
    args = ap.parse_args()
    torch.set_num_threads(args.torch_threads)
    task = make_task(args.task)
    model = load_skill_model(shipped_checkpoint(args.task))
    starts = heldout_starts(task, args.arms, seed=0)
    plant, ctl = make_loop(task, model, starts, args.threads)
    loop = ArmLoop(plant, ctl)
    ref_plant, ref_ctl = make_loop(task, model, starts, args.threads)
    fused_cycles(loop, 50)  # warm-up: kernels loaded, first contacts made
    stepwise_cycles(ref_plant, ref_ctl, 50)
    clock = Clock()
    ctl.tick = clock.wrap("skill", ctl.tick)
    plant.sensor.draw_noise = clock.wrap("sensor noise", plant.sensor.draw_noise)
    plant.sim.map_chunks = clock.wrap("kernel", plant.sim.map_chunks)
    # the step-by-step batch runs the same trajectories, so its held-part kernel and FDCC do the fused loop's work
    ref_clock = Clock()
    ref_ctl.tick = ref_clock.wrap("skill", ref_ctl.tick)
    ref_plant.sim.map_chunks = ref_clock.wrap("contact", ref_plant.sim.map_chunks)
    ref_ctl.wrench.fdcc.step = ref_clock.wrap("fdcc", ref_ctl.wrench.fdcc.step)
    ref_stages: dict = {}
    fused, stepwise = [], []
    fused_wall = 0.0
    for _ in range(args.repeats):
        t = fused_cycles(loop, args.cycles)
        fused_wall += t
        fused.append(args.arms * args.cycles / t)
        stepwise.append(args.arms * args.cycles / stepwise_cycles(ref_plant, ref_ctl, args.cycles, ref_stages))
    touching = float((plant.part_state().contacts > 0).float().mean())
    loops = []
    singles = [make_loop(task, model, starts[i:i + 1], 1) for i in range(args.loop_arms)]
    for p, c in singles:
        stepwise_cycles(p, c, 50)
    n_loop = max(args.cycles // 5, 20)
    for _ in range(args.repeats):
        t = sum(stepwise_cycles(p, c, n_loop) for p, c in singles)
        loops.append(args.loop_arms * n_loop / t)
    rate, step_rate, loop_rate = statistics.median(fused), statistics.median(stepwise), statistics.median(loops)
    n = args.cycles * args.repeats
    per_cycle = {k: 1e3 * v / n for k, v in clock.wall.items()}
    per_cycle["python"] = 1e3 * fused_wall / n - sum(per_cycle.values())
    cpu_us = {k: 1e6 * clock.cpu[k] / (n * args.arms) for k in ("kernel", "skill", "sensor noise")}
    parts = {k: 1e6 * ref_clock.cpu[k] / (n * args.arms) for k in ("fdcc", "contact")}
    split_us = {**cpu_us, **parts, "plant": cpu_us["kernel"] - parts["fdcc"] - parts["contact"]}
    ref_stages["skill"] = ref_clock.wall["skill"]
    ref_stages["skill+fdcc"] -= ref_stages["skill"]
    ref_per_cycle = {("fdcc" if k == "skill+fdcc" else k): 1e3 * v / n for k, v in ref_stages.items()}
    load = os.getloadavg()[0]
    print(f"{args.task}: {args.arms} arms, fused arm loop {rate:,.0f} arm-cycles/s (median of {args.repeats}); step by "
          f"step {step_rate:,.0f} ({rate / step_rate:.1f}x); one arm at a time {loop_rate:,.0f} ({rate / loop_rate:.0f}x); "
          f"{100 * touching:.0f} % of parts in contact; load average {load:.1f}")
    print("fused, ms per cycle: " + ", ".join(f"{k} {v:.2f}" for k, v in per_cycle.items()))
    print("fused, CPU us per arm-cycle: " + ", ".join(f"{k} {v:.2f}" for k, v in split_us.items())
          + " (fdcc and contact: their own launches in the step-by-step run, the same work; plant: the rest of the "
            "kernel)")
    print("step by step, ms per cycle: " + ", ".join(f"{k} {v:.2f}" for k, v in ref_per_cycle.items()))
    print(f"1000 trials x 60 s at 500 Hz would take {1000 * 30000 / rate / 60:.1f} min at this rate (no early exits)")
    print(json.dumps({"task": args.task, "arms": args.arms, "arm_cycles_per_s": rate,
                      "stepwise_arm_cycles_per_s": step_rate, "loop_arm_cycles_per_s": loop_rate,
                      "ratio_vs_stepwise": rate / step_rate, "ratio_vs_loop": rate / loop_rate, "threads": args.threads,
                      "torch_threads": args.torch_threads,
                      "contact_fraction": touching, "load_average": load, "stages_ms_per_cycle": per_cycle,
                      "cpu_us_per_arm_cycle": split_us, "stepwise_stages_ms_per_cycle": ref_per_cycle}))


if __name__ == "__main__":
    main()
