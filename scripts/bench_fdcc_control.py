"""Benchmark of one FDCC control cycle (Algorithm 1, one internal iteration, full net force eq. 4.1), UR10 float64.

µs per robot per control cycle at B in {1, 1024, 4096} for
  * the fused control kernel (the default),
  * the torch reference path on the fused Warp FK/J/H kernel (the previous default),
  * the torch reference path on pytorch-kinematics (fully eager),
  * the fused kernel with cartesian_controllers' choices (``reference_compliance_control()``: link-mass model,
    forward Euler with velocity decay, synchronized feedback with its extra FK at the last command, error clamp,
    stiffness in the controlled frame),
all in this run. Medians over repeats, of wall time and of process CPU time (the machine may be shared: a
process-time figure below the wall figure means the process waited for a core). The last line is one JSON object.

    python scripts/bench_fdcc_control.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
import warp as wp

from fdcc_batched import load_robot
from fdcc_batched.control import FDCC, compliance_control, reference_compliance_control


def cycle_us(ctrl: FDCC, B: int, repeats: int, seed: int = 0) -> tuple[float, float]:
    """Median wall and process-time µs per robot of :meth:`FDCC.step` on ``B`` random UR10 states."""
    g = torch.Generator().manual_seed(seed)
    robot = ctrl.robot
    q = robot.sample_configurations(B, g, -2.0, 2.0)
    x_d = ctrl.pose(q + 0.05)
    z = torch.zeros(B, 6, dtype=torch.float64)
    f = 0.1 * torch.randn(B, 6, generator=g, dtype=torch.float64)
    state = ctrl.initial_state(q)
    ctrl.step(state, x_d, z, z, q, state.q_dot, f)  # warm-up (kernel load, allocator, recorded launch)
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        ctrl.step(state, x_d, z, z, q, state.q_dot, f)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall) / B * 1e6, statistics.median(cpu) / B * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads (1 avoids pool hand-offs)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    wp.config.quiet = True
    robot = load_robot("ur10")
    cfg = compliance_control(K=100.0, D=10.0, K_P=0.1, dt=0.01, integration="accumulating", feedback="measured")
    variants = {
        "fused": (FDCC(robot, cfg), args.repeats),
        "torch_warp_kin": (FDCC(robot, cfg, fused=False), max(3, args.repeats // 3)),
        "torch_pk": (FDCC(robot, cfg, fused=False, fused_kinematics=False), 3),
        "fused_cartesian_controllers": (FDCC(robot, reference_compliance_control()), args.repeats),
    }
    rows: dict[int, dict[str, tuple[float, float]]] = {}
    for B in (1, 1024, 4096):
        rows[B] = {name: cycle_us(ctrl, B, reps) for name, (ctrl, reps) in variants.items()}
        print(f"B={B:5d}  " + "  ".join(f"{name} {w:9.3f} (cpu {c:8.3f})" for name, (w, c) in rows[B].items()),
              flush=True)
    r = rows[4096]
    print(json.dumps({"robots": 4096, "us_per_robot_cycle": round(r["fused"][0], 4),
                      "process_us_per_robot_cycle": round(r["fused"][1], 4),
                      "torch_reference_us": round(r["torch_warp_kin"][0], 4),
                      "eager_reference_us": round(r["torch_pk"][0], 4),
                      "speedup_vs_torch_reference": round(r["torch_warp_kin"][0] / r["fused"][0], 2),
                      "speedup_vs_eager": round(r["torch_pk"][0] / r["fused"][0], 2),
                      "us_per_robot_cycle_B1024": round(rows[1024]["fused"][0], 4),
                      "us_per_cycle_B1": round(rows[1]["fused"][0], 1), "target_us": 1.0,
                      "cartesian_controllers_config_us": round(r["fused_cartesian_controllers"][0], 4),
                      "cartesian_controllers_config_process_us": round(r["fused_cartesian_controllers"][1], 4),
                      "cartesian_controllers_vs_default": round(r["fused_cartesian_controllers"][0] / r["fused"][0], 2)}))


if __name__ == "__main__":
    main()
