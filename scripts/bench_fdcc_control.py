"""Benchmark of one FDCC control cycle (Algorithm 1, one internal iteration, full net force eq. 4.1), UR10 float64.

µs per robot per control cycle at B in {1, 1024, 4096} for the controller on the fused Warp kinematics
(the default) and, as the in-run reference, the same controller on the eager pytorch-kinematics path.
Medians over repeats. The last line is one JSON object.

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
from fdcc_batched.control import FDCC, compliance_control


def cycle_us(ctrl: FDCC, B: int, repeats: int, seed: int = 0) -> float:
    """Median µs per robot of :meth:`FDCC.step` on a batch of ``B`` random UR10 states."""
    g = torch.Generator().manual_seed(seed)
    robot = ctrl.robot
    q = robot.sample_configurations(B, g, -2.0, 2.0)
    x_d = ctrl.pose(q + 0.05)
    z = torch.zeros(B, 6, dtype=torch.float64)
    f = 0.1 * torch.randn(B, 6, generator=g, dtype=torch.float64)
    state = ctrl.initial_state(q)
    ctrl.step(state, x_d, z, z, q, state.q_dot, f)  # warm-up (kernel load, allocator)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ctrl.step(state, x_d, z, z, q, state.q_dot, f)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) / B * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads (1 avoids pool hand-offs)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    wp.config.quiet = True
    robot = load_robot("ur10")
    cfg = compliance_control(K=100.0, D=10.0, K_P=0.1, dt=0.01, integration="accumulating", feedback="measured")
    fused = FDCC(robot, cfg, fused=True)
    eager = FDCC(robot, cfg, fused=False)
    rows = {}
    for B in (1, 1024, 4096):
        rows[B] = {"fused": cycle_us(fused, B, args.repeats), "eager": cycle_us(eager, B, max(3, args.repeats // 3))}
        print(f"B={B:5d}  fused {rows[B]['fused']:9.3f} µs/robot/cycle   eager pk {rows[B]['eager']:9.3f}   "
              f"speed-up {rows[B]['eager'] / rows[B]['fused']:.1f}x")
    print(json.dumps({"robots": 4096, "us_per_robot_cycle": round(rows[4096]["fused"], 4),
                      "eager_reference_us": round(rows[4096]["eager"], 4),
                      "speedup_vs_eager": round(rows[4096]["eager"] / rows[4096]["fused"], 2),
                      "us_per_robot_cycle_B1024": round(rows[1024]["fused"], 4),
                      "us_per_cycle_B1": round(rows[1]["fused"], 1), "target_us": 1.0}))


if __name__ == "__main__":
    main()
