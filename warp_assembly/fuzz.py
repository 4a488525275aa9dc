"""Fuzzing the batched simulator: random wrenches up to and beyond the limits, random poses near and inside
the parts, random parameters within their validated ranges, NaN injections and resets, on any task.

Two properties are checked on every frame: no non-finite value escapes into the public state (``x``,
``x_dot``, ``contact_wrench``, ``max_depth``) of any world, flagged or not; and no world influences another:
a small *witness* simulator runs the first ``witnesses`` worlds alone, on the same inputs, and must agree
with the big batch bit for bit. Library code: ``scripts/fuzz_sim.py`` and the tests call :func:`fuzz_task`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from warp_assembly.sim import AssemblySim, SimParams
from warp_assembly.sim.status import Status, status_name

#: validated ranges (SimParams.__post_init__ accepts them) from which a fuzz run draws its parameters, log-uniform
PARAM_RANGES = {
    "mass": (0.02, 1.0), "d_lin": (200.0, 5000.0), "d_rot": (0.5, 20.0), "k_p": (2.0e4, 1.0e6),
    "k_d": (1.0, 200.0), "mu": (0.01, 1.5), "k_t": (2.0e4, 1.0e6), "c_stick": (1.0e4, 1.0e7), "max_speed": (0.2, 2.0),
}


class FuzzFailure(AssertionError):
    """A non-finite value escaped or two worlds influenced each other (the message says where)."""


@dataclass
class FuzzReport:
    """What one task's fuzz run did. ``substeps`` counts env-substeps (worlds x frames x substeps)."""

    task: str
    worlds: int
    frames: int
    substeps: int
    wall_s: float
    params: dict
    flagged: dict[str, int] = field(default_factory=dict)  # status name -> worlds flagged (summed over resets)
    nan_injections: int = 0
    resets: int = 0

    @property
    def substeps_per_s(self) -> float:
        return self.substeps / self.wall_s if self.wall_s > 0 else math.nan


def random_params(base: SimParams, rng: np.random.Generator) -> SimParams:
    """``base`` with every parameter of :data:`PARAM_RANGES` drawn log-uniformly from its range."""
    draws = {k: float(math.exp(rng.uniform(math.log(lo), math.log(hi)))) for k, (lo, hi) in PARAM_RANGES.items()}
    moments = tuple(float(v) for v in np.asarray(base.inertia) * math.exp(rng.uniform(math.log(0.3), math.log(3.0))))
    return replace(base, inertia=moments, **draws)


def random_wrenches(task, B: int, g: torch.Generator) -> torch.Tensor:
    """``(B, 6)`` wrenches: most within the teach-device limits, some up to 3x beyond, 0.2 % far beyond
    the simulator's ``wrench_limit`` (which flags them)."""
    lim = torch.tensor([task.force_limit] * 3 + [task.torque_limit] * 3)
    u = torch.rand(B, 1, generator=g)
    scale = torch.where(u < 0.8, 1.0, torch.where(u < 0.998, 3.0, 1.0e4))
    return (2 * torch.rand(B, 6, generator=g) - 1) * lim * scale


def random_poses(task, n: int, g: torch.Generator) -> torch.Tensor:
    """``(n, 7)`` poses: sampler starts, moved by up to a part size towards and into the passive part, tilted."""
    start = task.sample_start_poses(n, g)
    extent = float(np.max(task.active.mesh.extents))
    # pull a random fraction of the way to the goal (x = 0 is assembled), past it for some: inside the parts
    frac = 1.05 * torch.rand(n, 1, generator=g)
    x = start.clone()
    x[:, :3] = start[:, :3] * (1 - frac) + 0.02 * extent * torch.randn(n, 3, generator=g)
    tilt = 0.03 * torch.randn(n, 3, generator=g)
    q = torch.cat([torch.ones(n, 1), 0.5 * tilt], 1)
    q = q / q.norm(dim=1, keepdim=True)
    w1, v1 = start[:, 3:4], start[:, 4:]
    w2, v2 = q[:, :1], q[:, 1:]
    x[:, 3:4] = w1 * w2 - (v1 * v2).sum(1, keepdim=True)
    x[:, 4:] = w1 * v2 + w2 * v1 + torch.cross(v1, v2, dim=1)
    x[:, 3:] = x[:, 3:] / x[:, 3:].norm(dim=1, keepdim=True)
    return x


def task_from_config(name: str, root=None):
    """The task as ``configs/task/<name>.yaml`` defines it (mesh_pair needs its mesh paths from there)."""
    from pathlib import Path

    from omegaconf import OmegaConf

    from warp_assembly.tasks.library import make_task

    root = Path(__file__).resolve().parents[1] if root is None else Path(root)
    cfg = OmegaConf.load(root / "configs" / "task" / f"{name}.yaml")
    return make_task(cfg.name, **OmegaConf.to_container(cfg.kwargs, resolve=True))


def _check_finite(state, task: str, frame: int) -> None:
    for key in ("x", "x_dot", "contact_wrench", "max_depth"):
        v = getattr(state, key)
        if not bool(torch.isfinite(v.sum())) and not bool(torch.isfinite(v).all()):
            bad = (~torch.isfinite(v.reshape(v.shape[0], -1)).all(1)).nonzero()[:, 0].tolist()[:8]
            raise FuzzFailure(f"{task}: non-finite {key} escaped in worlds {bad} at frame {frame}")


def fuzz_task(task, worlds: int, frames: int, seed: int, witnesses: int = 8, reset_every: int = 25,
              nan_rate: float = 2e-3, device: str = "cpu", threads: int | None = None) -> FuzzReport:
    """Fuzz ``task`` with ``worlds`` worlds for ``frames`` frames; raise :class:`FuzzFailure` on a violation.

    Every ``reset_every`` frames the flagged worlds (and a random 5 %) restart at :func:`random_poses`;
    each frame a world's wrench is NaN/inf with probability ``nan_rate``.
    """
    if not 1 <= witnesses <= worlds:
        raise ValueError(f"witnesses must be in [1, worlds={worlds}], got {witnesses}")
    rng = np.random.default_rng(seed)
    g = torch.Generator().manual_seed(int(rng.integers(2**31)))
    params = random_params(task.sim_params, rng)
    big = AssemblySim(task, worlds, params=params, device=device, threads=threads)
    wit = AssemblySim(task, witnesses, params=params, device=device, threads=1)
    x0 = random_poses(task, worlds, g)
    big.reset(x0)
    wit.reset(x0[:witnesses])
    flagged: dict[str, int] = {}
    nan_count = resets = 0
    t0 = time.perf_counter()
    for k in range(frames):
        f = random_wrenches(task, worlds, g)
        poison = torch.rand(worlds, generator=g) < nan_rate
        if bool(poison.any()):
            cols = torch.randint(0, 6, (worlds,), generator=g)
            vals = torch.tensor([math.nan, math.inf, -math.inf])[torch.randint(0, 3, (worlds,), generator=g)]
            f[poison, cols[poison]] = vals[poison]
            nan_count += int(poison.sum())
        s = big.step(f)
        w = wit.step(f[:witnesses])
        _check_finite(s, task.name, k)
        for key in ("x", "x_dot", "contact_wrench", "max_depth", "contacts", "status"):
            if not torch.equal(getattr(s, key)[:witnesses], getattr(w, key)):
                raise FuzzFailure(f"{task.name}: witness worlds differ from the batch in {key} at frame {k} "
                                  "(cross-world contamination)")
        if (k + 1) % reset_every == 0:
            st = s.status
            for code in st[st != Status.OK].tolist():
                flagged[status_name(code)] = flagged.get(status_name(code), 0) + 1
            again = (st != 0) | (torch.rand(worlds, generator=g) < 0.05)
            idx = again.nonzero()[:, 0]
            if len(idx):
                poses = random_poses(task, len(idx), g)
                big.reset(poses, worlds=idx)
                wi = idx < witnesses
                if bool(wi.any()):
                    wit.reset(poses[wi], worlds=idx[wi])
                resets += len(idx)
    wall = time.perf_counter() - t0
    st = big.state().status
    for code in st[st != Status.OK].tolist():
        flagged[status_name(code)] = flagged.get(status_name(code), 0) + 1
    return FuzzReport(task=task.name, worlds=worlds, frames=frames, substeps=worlds * frames * params.substeps,
                      wall_s=wall, params={k: getattr(params, k) for k in PARAM_RANGES}, flagged=flagged,
                      nan_injections=nan_count, resets=resets)
