"""One benchmark, three engines: ours, Newton and native MuJoCo on the same round peg-in-hole (issue 10).

Every engine gets the same geometry (``make_task("peg_in_hole")``: IndustReal 8 mm round peg in an 8.1 mm
hole; MuJoCo and Newton build the round hole from boxes around a regular polygon, see
``mujoco_reference``), the same B start poses (``starts``) and the same per-frame wrench arrays
(``schedule``: a seeded push + wiggle, computed once and fed to all), 100 Hz frames of 2 steps of 5 ms,
and the same number of CPU threads. A world is *unstable* when its engine flags it or when it breaks the
common check ``common_unstable`` (non-finite, faster than 1 m/s, through the plate by more than 2 mm);
unstable worlds are excluded from the throughput (``B_stable * frames / seconds``).
"""

from __future__ import annotations

import math
import statistics
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch

from warp_assembly.bench import mujoco_reference as mj

FRAME_DT = 0.01
SUBSTEPS = 2


def schedule(B: int, frames: int, seed: int = 0) -> np.ndarray:
    """(frames, B, 6) float32 wrench ``[f, tau]`` per frame: a seeded push + wiggle.

    Per world: a downward push of 15-25 N, a lateral force of 0-2 N in a random direction (presses the peg
    onto the hole's wall), and a circular wiggle torque of 0.2-0.4 N m about x and y at 1.5-2.5 Hz with a
    random phase; the push's magnitude also varies by +-20 % at 0.7 Hz. Only a function of the frame index.
    """
    g = np.random.default_rng(seed)
    push = g.uniform(15.0, 25.0, B)
    lat = g.uniform(0.0, 2.0, B)
    ang = g.uniform(0.0, 2 * math.pi, B)
    amp = g.uniform(0.2, 0.4, B)
    freq = g.uniform(1.5, 2.5, B)
    phase = g.uniform(0.0, 2 * math.pi, B)
    t = (np.arange(frames) * FRAME_DT)[:, None]
    out = np.zeros((frames, B, 6), np.float32)
    out[:, :, 0] = lat * np.cos(ang)
    out[:, :, 1] = lat * np.sin(ang)
    out[:, :, 2] = -push * (1.0 + 0.2 * np.sin(2 * math.pi * 0.7 * t + phase))
    out[:, :, 3] = amp * np.sin(2 * math.pi * freq * t + phase)
    out[:, :, 4] = amp * np.cos(2 * math.pi * freq * t + phase)
    return out


def starts(task, B: int, seed: int = 0) -> np.ndarray:
    """(B, 7) float32 poses: the peg's bottom 1 mm inside the hole's entry, offset <= 20 um, tilt <= 0.2 deg.

    Collision-free in our geometry (``task.start_is_free``) and, being within the clearance of the round
    hole's inscribed polygon, in the box-built holes too. Any yaw (the peg is round).
    """
    g = np.random.default_rng(seed + 1)
    entry = task.info["entry_z"]  # A's z with the peg's bottom at the hole's entry
    out = []
    while sum(len(o) for o in out) < B:
        n = 2 * B
        r = 2.0e-5 * np.sqrt(g.uniform(0, 1, n))
        a = g.uniform(0, 2 * math.pi, n)
        tilt = math.radians(0.2) * g.uniform(0, 1, n)
        ta = g.uniform(0, 2 * math.pi, n)
        yaw = g.uniform(-math.pi, math.pi, n)
        # q = q_tilt * q_yaw, scalar first
        qt = np.stack([np.cos(tilt / 2), np.cos(ta) * np.sin(tilt / 2), np.sin(ta) * np.sin(tilt / 2), 0 * tilt], 1)
        qy = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], 1)
        w1, x1, y1, z1 = qt.T
        w2, x2, y2, z2 = qy.T
        q = np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                      w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], 1)
        p = np.stack([r * np.cos(a), r * np.sin(a), np.full(n, entry - 0.001)], 1)
        cand = np.concatenate([p, q], 1).astype(np.float32)
        out.append(cand[task.start_is_free(cand)])
    return np.concatenate(out)[:B]


def common_unstable(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(B,) bool from poses ``x`` (T, B, 7) and linear velocities ``v`` (T, B, 3) after each frame.

    Non-finite, faster than 1 m/s (our ``max_speed``), or the peg's bottom centre more than 2 mm (our
    ``max_penetration``) through the floor or, below the entry, radially through the wall.
    """
    finite = np.isfinite(x).all(axis=(0, 2)) & np.isfinite(v).all(axis=(0, 2))
    with np.errstate(invalid="ignore"):
        fast = (np.linalg.norm(v, axis=2) > 1.0).any(axis=0)
        w, qx, qy, qz = x[..., 3], x[..., 4], x[..., 5], x[..., 6]
        # the body z axis in O: third column of R(q)
        ax = np.stack([2 * (qx * qz + w * qy), 2 * (qy * qz - w * qx), 1 - 2 * (qx * qx + qy * qy)], -1)
        bottom = x[..., :3] - mj.PEG_HALF_LENGTH * ax
        radial = np.linalg.norm(bottom[..., :2], axis=-1)
        floor = (bottom[..., 2] < mj.FLOOR_Z - 2.0e-3).any(axis=0)
        wall = ((bottom[..., 2] < mj.ENTRY_Z) & (radial > mj.HOLE_RADIUS - mj.PEG_RADIUS + 2.0e-3)).any(axis=0)
    return ~finite | fast | floor | wall


def _result(engine: str, B: int, timed_frames: int, seconds: float, unstable: np.ndarray, in_contact: float,
            threads: int, **extra) -> dict:
    stable = int(B - unstable.sum())
    r = {"engine": engine, "worlds": B, "threads": threads, "seconds": seconds,
         "env_frames_per_s": stable * timed_frames / seconds, "env_frames_per_s_per_core": stable * timed_frames / seconds / threads,
         "unstable_fraction": float(unstable.mean()), "in_contact_fraction": in_contact}
    r.update(extra)
    return r


def run_ours(task, x0: np.ndarray, sched: np.ndarray, warm: int, threads: int) -> dict:
    """Our simulator: ``warm`` untimed frames, then the rest of ``sched`` timed, frame by frame."""
    from warp_assembly.sim import AssemblySim

    B = x0.shape[0]
    sim = AssemblySim(task, B, threads=threads)
    sim.reset(torch.from_numpy(x0))
    f = torch.from_numpy(sched)
    xs, vs, touching = [], [], []
    for k in range(warm):
        s = sim.step(f[k])
        xs.append(s.x.numpy().copy()), vs.append(s.x_dot[:, :3].numpy().copy())
    t = time.perf_counter()
    for k in range(warm, len(sched)):
        sim.step(f[k], export=False)
    seconds = time.perf_counter() - t
    s = sim.state()
    flagged = np.zeros(B, bool)
    flagged[list(sim.unstable().keys())] = True
    xs.append(s.x.numpy()), vs.append(s.x_dot[:, :3].numpy())
    unstable = flagged | common_unstable(np.stack(xs), np.stack(vs))
    in_contact = float(((s.contacts > 0).numpy() & ~unstable).mean())
    return _result("ours", B, len(sched) - warm, seconds, unstable, in_contact, len(sim._chunks),
                   flagged_fraction=float(flagged.mean()), final_z_mean=float(s.x[:, 2].mean()))


def run_mujoco(x0: np.ndarray, sched: np.ndarray, warm: int, threads: int, sides: int = 24) -> dict:
    """Native MuJoCo through ``mujoco.rollout`` (C++ thread pool, one ``MjData`` per thread)."""
    m = mj.build_model(sides)
    B = x0.shape[0]
    # warm-up and timed part as two rollouts: the second starts from the first's final full state
    st_w, found_w, _ = mj.run_rollout(x0, sched[:warm], SUBSTEPS, threads, model=m)
    import mujoco

    nq = m.nq
    st, found, seconds = _rollout_from_state(m, st_w[-1], sched[warm:], threads)
    full = np.concatenate([st_w, st])
    # FULLPHYSICS state: [time, qpos (7), qvel (6), ...]
    x = full[:, :, 1:1 + nq]
    v = full[:, :, 1 + nq:1 + nq + 3]
    unstable = common_unstable(x, v)
    in_contact = float(((found[-1] > 0) & ~unstable).mean())
    del mujoco
    return _result("mujoco", B, len(sched) - warm, seconds, unstable, in_contact, threads,
                   path=f"mujoco.rollout (native C++, {threads} threads)", final_z_mean=float(x[-1, :, 2].mean()))


def _rollout_from_state(m, init: np.ndarray, sched: np.ndarray, threads: int):
    import mujoco
    from mujoco import rollout

    B = init.shape[0]
    T = sched.shape[0]
    ctrl = np.zeros((B, T * SUBSTEPS, m.nbody * 6))
    ctrl[:, :, 6:12] = np.repeat(np.transpose(sched, (1, 0, 2)), SUBSTEPS, axis=1)
    datas = [mujoco.MjData(m) for _ in range(threads)]
    with rollout.Rollout(nthread=threads) as r:
        t = time.perf_counter()
        state, sensordata = r.rollout(m, datas, init, ctrl, control_spec=mujoco.mjtState.mjSTATE_XFRC_APPLIED,
                                      nstep=T * SUBSTEPS)
        seconds = time.perf_counter() - t
    return (np.transpose(state[:, SUBSTEPS - 1::SUBSTEPS], (1, 0, 2)),
            np.transpose(sensordata[:, SUBSTEPS - 1::SUBSTEPS, 0], (1, 0)), seconds)


def run_newton(x0: np.ndarray, sched: np.ndarray, warm: int, threads: int, solver: str = "semi_implicit",
               mass_scale: float = 1000.0, sides: int = 24) -> dict:
    """Newton on the same geometry: ``threads`` independent models of B / threads worlds, one per thread."""
    import warp as wp

    from warp_assembly.bench.newton_reference import newton_round_chunk

    B = x0.shape[0]
    bounds = np.linspace(0, B, threads + 1).astype(int)
    chunks = [newton_round_chunk(x0[a:b], sides, solver, mass_scale) for a, b in zip(bounds[:-1], bounds[1:])]
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    xs, vs = [], []

    def frame(k):
        def one(ci):
            a, b = bounds[ci], bounds[ci + 1]
            chunks[ci].frame(sched[k, a:b], SUBSTEPS, FRAME_DT / SUBSTEPS)
        if pool is None or k == 0:  # the first frame compiles Newton's kernels: one thread at a time
            for ci in range(threads):
                one(ci)
        else:
            list(pool.map(one, range(threads)))

    def record():
        q = np.concatenate([c.pose() for c in chunks])
        v = np.concatenate([c.lin_vel() for c in chunks])
        xs.append(q), vs.append(v)

    for k in range(warm):
        frame(k)
        record()
    wp.synchronize()
    t = time.perf_counter()
    for k in range(warm, len(sched)):
        frame(k)
    wp.synchronize()
    seconds = time.perf_counter() - t
    record()
    unstable = common_unstable(np.stack(xs), np.stack(vs))
    touching = np.concatenate([c.touching() for c in chunks])
    if pool is not None:
        pool.shutdown()
    return _result("newton", B, len(sched) - warm, seconds, unstable, float((touching & ~unstable).mean()), threads,
                   solver=solver, mass_scale=mass_scale, final_z_mean=float(xs[-1][:, 2].mean()))


def median_of(fn, repeats: int) -> dict:
    """Run ``fn()`` ``repeats`` times; the result whose throughput is the median."""
    rs = [fn() for _ in range(repeats)]
    med = statistics.median_low([r["env_frames_per_s"] for r in rs])
    r = next(r for r in rs if r["env_frames_per_s"] == med)
    r["repeats"] = [round(x["env_frames_per_s"]) for x in rs]
    return r
