"""Benchmark: env-frames/s of ours, Newton and native MuJoCo on the same round peg-in-hole, threads equal.

    python scripts/bench_sim.py [--worlds 4096] [--threads 2] [--frames 20] [--warm 20] [--repeats 3]
                                [--engines ours newton mujoco] [--extra-tasks toy_brick satellite_cube mesh_pair]

An env-frame is one 100 Hz frame of one world (2 steps of 5 ms). In one run every engine gets the same
geometry (``make_task("peg_in_hole")``, the IndustReal 8 mm pair; MuJoCo and Newton with the round hole
built from 24 boxes), the same start poses (peg 1 mm inside the entry) and the same seeded push + wiggle
wrench schedule, one array per frame fed to all (``warp_assembly.bench.fair``). ``--warm`` frames are
stepped untimed, the next ``--frames`` timed; median of ``--repeats`` runs from the start. Worlds flagged
by their engine or by the common check (non-finite, > 1 m/s, > 2 mm through the plate) are excluded from
the throughput; the fractions in contact and unstable are printed. ``--extra-tasks`` adds our own
throughput on other tasks (push + wiggle feedback, not compared). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import torch
from omegaconf import OmegaConf

from warp_assembly.bench import fair
from warp_assembly.tasks.library import make_task

TASK_CONFIGS = "configs/task/{}.yaml"


def load_task(name: str):
    cfg = OmegaConf.load(TASK_CONFIGS.format(name))
    return make_task(cfg.name, **OmegaConf.to_container(cfg.kwargs, resolve=True)), cfg


def extra_task(name: str, worlds: int, frames: int, threads: int) -> dict:
    """Our throughput on another task: push + wiggle feedback from the task's own starts (not compared)."""
    from warp_assembly.demos.open_loop import push_wrench, wiggle_torque
    from warp_assembly.sim import AssemblySim

    task, cfg = load_task(name)
    sim = AssemblySim(task, worlds, threads=threads)
    state = sim.reset(task.sample_start_poses(worlds, torch.Generator().manual_seed(0)))
    axis = None if cfg.strategy_axis is None else tuple(cfg.strategy_axis)

    def wrench(s):
        return push_wrench(s.x, 20.0, axis, 2e4, tuple(cfg.aim_point)) + wiggle_torque(sim.time, worlds, 0.5, 2.0)

    for _ in range(600):
        state = sim.step(wrench(state))
        if (state.contacts > 0).float().mean() > 0.98:
            break
    f = wrench(state)
    t = time.perf_counter()
    for _ in range(frames):
        sim.step(f, export=False)
    s = time.perf_counter() - t
    ok = worlds - len(sim.unstable())
    return {"task": name, "worlds": worlds, "env_frames_per_s": ok * frames / s,
            "in_contact": float((sim.state().contacts > 0).float().mean()), "threads": len(sim._chunks)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, default=4096)
    ap.add_argument("--threads", type=int, default=None, help="CPU threads for every engine (default: all cores)")
    ap.add_argument("--frames", type=int, default=20, help="timed frames per repeat")
    ap.add_argument("--warm", type=int, default=20, help="untimed frames first (into contact)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--engines", nargs="+", default=["ours", "newton", "mujoco"])
    ap.add_argument("--newton-solver", default="semi_implicit")
    ap.add_argument("--newton-mass-scale", type=float, default=1000.0)
    ap.add_argument("--sides", type=int, default=24, help="polygon sides of the box-built hole (Newton, MuJoCo)")
    ap.add_argument("--extra-tasks", nargs="*", default=[])
    a = ap.parse_args()
    threads = a.threads or (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count())
    task, _ = load_task("peg_in_hole")
    B = a.worlds
    x0 = fair.starts(task, B, a.seed)
    sched = fair.schedule(B, a.warm + a.frames, a.seed)
    print(f"load average before: {os.getloadavg()}", flush=True)
    runs = {
        "ours": lambda: fair.run_ours(task, x0, sched, a.warm, threads),
        "mujoco": lambda: fair.run_mujoco(x0, sched, a.warm, threads, a.sides),
        "newton": lambda: fair.run_newton(x0, sched, a.warm, threads, a.newton_solver, a.newton_mass_scale, a.sides),
    }
    res = {}
    for name in a.engines:
        try:
            r = fair.median_of(runs[name], a.repeats)
        except Exception as exc:  # a reference is reported as missing, never faked
            print(f"{name} unavailable: {exc!r}", flush=True)
            continue
        res[name] = r
        print(f"{name:7s} B={B} threads={r['threads']}: {r['env_frames_per_s']:9.0f} env-frames/s "
              f"({r['env_frames_per_s_per_core']:8.0f} per core; repeats {r['repeats']}), "
              f"in contact {100 * r['in_contact_fraction']:.1f} %, unstable {100 * r['unstable_fraction']:.1f} %"
              + (f", {r['solver']} mass x{r['mass_scale']:g}" if name == "newton" else "")
              + (f", {r['path']}" if name == "mujoco" else ""), flush=True)
    for name in a.extra_tasks:
        r = extra_task(name, B, a.frames, threads)
        print(f"ours {name:15s} B={B}: {r['env_frames_per_s']:9.0f} env-frames/s "
              f"(in contact {100 * r['in_contact']:.0f} %, {r['threads']} threads)", flush=True)
    print(f"load average after: {os.getloadavg()}", flush=True)

    def fps(n):
        return res[n]["env_frames_per_s"] if n in res else None

    ours, nf, mf = fps("ours"), fps("newton"), fps("mujoco")
    print(json.dumps({
        "task": "peg_in_hole", "worlds": B, "env_frames_per_s": ours,
        "newton_env_frames_per_s": nf, "ratio_vs_newton": ours / nf if ours and nf else None,
        "mujoco_env_frames_per_s": mf, "ratio_vs_mujoco": ours / mf if ours and mf else None,
        "threads": threads,
        "in_contact": {k: v["in_contact_fraction"] for k, v in res.items()},
        "unstable": {k: v["unstable_fraction"] for k, v in res.items()},
    }))


if __name__ == "__main__":
    main()
