"""Benchmark of the FD mapping q_ddot = H^-1 J^T f (FK + J + virtual H + Cholesky solve), UR10, float64.

Measures in one run, on this machine:
  * the fused Warp kernel (fdcc_batched.fused.FusedFD) at B in {1, 1e3, 1e5},
  * the eager pytorch-kinematics + torch reference path (Robot.forward_dynamics) at B in {1, 1e3, 1e4},
  * pinocchio from a Python loop per configuration (crba + computeFrameJacobian + pin.cholesky decompose/solve).
Figures are medians over repeats, in µs per configuration. The last line is one JSON object.

    python scripts/bench_fdcc.py [--repeats 15] [--pin-configs 5000]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import pinocchio as pin
import torch

from assembly_common.warp_runtime import init_warp
from fdcc_batched import VirtualModel, load_robot
from fdcc_batched.fused import FusedFD
from fdcc_batched.virtual_model import virtual_body_inertias

GAMMA = 10.0


def median_us_per_config(fn, batch: int, repeats: int) -> float:
    fn()  # warm-up (kernel load, allocator)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) / batch * 1e6


def pinocchio_model(robot, model: VirtualModel):
    pm = pin.buildModelFromUrdf(robot.spec.source)
    fid = pm.getFrameId(robot.spec.ee_link)
    bodies = virtual_body_inertias(robot.spec, model)
    for i in range(robot.dof):
        pm.inertias[i + 1] = pin.Inertia(float(bodies.mass[i]), bodies.com[i], bodies.inertia[i])
    return pm, fid


def pinocchio_step_us(pm, fid, q: np.ndarray, f: np.ndarray, repeats: int) -> tuple[float, np.ndarray]:
    data = pm.createData()
    out = np.empty((q.shape[0], pm.nv))
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def loop():
        for b in range(q.shape[0]):
            pin.crba(pm, data, q[b])
            J = pin.computeFrameJacobian(pm, data, q[b], fid, frame)
            pin.cholesky.decompose(pm, data)
            out[b] = pin.cholesky.solve(pm, data, J.T @ f[b])

    return median_us_per_config(loop, q.shape[0], repeats), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--pin-configs", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    init_warp()

    robot = load_robot("ur10")
    model = VirtualModel(GAMMA)
    fused = FusedFD(robot, model)
    gen = torch.Generator().manual_seed(args.seed)
    q_all = robot.sample_configurations(100_000, gen)
    f_all = torch.randn(100_000, 6, dtype=torch.float64, generator=gen)

    rows = []
    for batch in (1, 1_000, 100_000):
        q, f = q_all[:batch].contiguous(), f_all[:batch].contiguous()
        out = torch.empty_like(q)
        reps = args.repeats if batch > 1 else 2000
        us = median_us_per_config(lambda: fused.joint_acceleration(q, f, out), batch, reps)
        rows.append(("fused warp", batch, us))
    for batch in (1, 1_000, 10_000):
        q, f = q_all[:batch].contiguous(), f_all[:batch].contiguous()
        reps = max(3, min(args.repeats, 200_000 // batch))
        with torch.no_grad():
            us = median_us_per_config(lambda: robot.forward_dynamics(q, f, GAMMA), batch, reps)
        rows.append(("eager torch (pk)", batch, us))

    pm, fid = pinocchio_model(robot, model)
    n_pin = args.pin_configs
    pin_us, pin_qdd = pinocchio_step_us(pm, fid, q_all[:n_pin].numpy(), f_all[:n_pin].numpy(), max(3, args.repeats // 3))
    fused_qdd = fused.joint_acceleration(q_all[:n_pin].contiguous(), f_all[:n_pin].contiguous()).numpy()
    agree = float(np.max(np.abs(fused_qdd - pin_qdd) / (1.0 + np.abs(pin_qdd))))

    print(f"FD mapping (FK + J + H + Cholesky solve), UR10, float64, gamma={GAMMA:g}; medians, µs/config")
    print(f"{'path':<18} {'batch':>7} {'us/config':>10} {'vs pinocchio':>13}")
    for path, batch, us in rows:
        print(f"{path:<18} {batch:>7} {us:>10.3f} {us / pin_us:>12.2f}x")
    print(f"{'pinocchio (py loop)':<18} {n_pin:>6} {pin_us:>10.3f} {1.0:>12.2f}x")
    print(f"fused vs pinocchio q_ddot: max relative difference {agree:.2e}; torch threads {torch.get_num_threads()}, "
          "Warp CPU kernels run on one thread")
    fused_1e5 = rows[2][2]
    print(json.dumps({"robot": "ur10", "batch": 100_000, "us_per_config": round(fused_1e5, 4),
                      "pinocchio_us_per_config": round(pin_us, 4), "ratio_vs_pinocchio": round(fused_1e5 / pin_us, 4)}))


if __name__ == "__main__":
    main()
