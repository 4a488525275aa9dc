"""Benchmark: env-frames/s of the batched assembly simulator, every world in contact.

    python scripts/bench_sim.py [--worlds 256 1024 4096] [--frames 30] [--tasks peg_in_hole toy_brick ...]

An env-frame is one 100 Hz frame of one world (all substeps inside). Worlds are first pushed into
contact (warm-up), then timed under a push + wiggle wrench; median of 5 repeats. In the same run the
same peg-in-hole on Newton's best stable CPU solver is measured as the reference
(``warp_assembly.bench.newton_reference``). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
from omegaconf import OmegaConf

from warp_assembly.sim import AssemblySim
from warp_assembly.strategies import push_wrench, wiggle_torque
from warp_assembly.tasks.library import make_task

TASK_CONFIGS = "configs/task/{}.yaml"


def load_task(name: str):
    cfg = OmegaConf.load(TASK_CONFIGS.format(name))
    return make_task(cfg.name, **OmegaConf.to_container(cfg.kwargs, resolve=True)), cfg


def measure(task, cfg, worlds: int, frames: int, repeats: int, threads: int | None) -> dict:
    sim = AssemblySim(task, worlds, threads=threads)
    state = sim.reset(task.sample_start_poses(worlds, torch.Generator().manual_seed(0)))
    axis = None if cfg.strategy_axis is None else tuple(cfg.strategy_axis)
    aim = tuple(cfg.aim_point)

    def wrench(s):
        return push_wrench(s.x, 20.0, axis, 2e4, aim) + wiggle_torque(sim.time, worlds, 0.5, 2.0)

    for _ in range(600):  # into contact
        state = sim.step(wrench(state))
        if (state.contacts > 0).float().mean() > 0.98:
            break
    f = wrench(state)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(frames):
            sim.step(f)
        times.append(time.perf_counter() - t)
    in_contact = float((sim.state().contacts > 0).float().mean())
    return {"task": task.name, "worlds": worlds, "env_frames_per_s": worlds * frames / statistics.median(times),
            "in_contact": in_contact, "threads": len(sim._chunks)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, nargs="+", default=[256, 1024, 4096])
    ap.add_argument("--tasks", nargs="+", default=["peg_in_hole", "toy_brick", "satellite_cube", "mesh_pair"])
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--newton-frames", type=int, default=20)
    a = ap.parse_args()
    rows = []
    for name in a.tasks:
        task, cfg = load_task(name)
        for B in a.worlds:
            r = measure(task, cfg, B, a.frames, a.repeats, a.threads)
            rows.append(r)
            print(f"{name:15s} B={B:5d}  {r['env_frames_per_s']:10.0f} env-frames/s  "
                  f"(in contact {100 * r['in_contact']:.0f} %, {r['threads']} threads)", flush=True)
    B = max(a.worlds)
    ours = next(r for r in rows if r["task"] == "peg_in_hole" and r["worlds"] == B) if "peg_in_hole" in a.tasks else rows[-1]
    newton = None
    try:
        from warp_assembly.bench.newton_reference import REFERENCE, newton_peg_in_hole

        newton = newton_peg_in_hole(num_worlds=B, frames=a.newton_frames, **REFERENCE)
        print(f"newton {newton.get('solver')} B={B}: {newton['env_frames_per_s']:.0f} env-frames/s "
              f"(stable={newton.get('stable')}, mass x{newton.get('mass_scale')})", flush=True)
    except Exception as exc:  # the reference is reported as missing, never faked
        print(f"newton reference unavailable: {exc}", flush=True)
    nf = None if newton is None else newton["env_frames_per_s"]
    print(json.dumps({"task": ours["task"], "worlds": ours["worlds"], "env_frames_per_s": ours["env_frames_per_s"],
                      "newton_env_frames_per_s": nf, "ratio_vs_newton": None if not nf else ours["env_frames_per_s"] / nf}))


if __name__ == "__main__":
    main()
