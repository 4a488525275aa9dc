"""The frame kernel's clearance bounds (``AssemblySim(clearance_bounds=True)``, kernels.frame_world) skip only
samples that cannot touch: every state, contact wrench and flag equals the unbounded kernel's bit for bit."""

import math
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from assembly_common.pose import quat_mul
from warp_assembly.demos.open_loop import push_wrench, wiggle_torque
from warp_assembly.fuzz import task_from_config
from warp_assembly.sim import AssemblySim
from warp_assembly.sim.coupling import CouplingConfig


CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "task"
YAW = torch.tensor([[math.cos(0.002), 0.0, 0.0, math.sin(0.002)]])  # [qw, qx, qy, qz]: 4 mrad about z


def _trajectory(task, cfg, start_scale: float, bounds: bool, coupled: bool, B: int = 16, frames: int = 120):
    """Per frame ``(B, 27)`` state rows and the simulator; the starts' positions scaled towards the goal."""
    coupling = CouplingConfig() if coupled else None
    sim = AssemblySim(task, B, threads=2, coupling=coupling, clearance_bounds=bounds)
    starts = task.sample_start_poses(B, torch.Generator().manual_seed(3))
    starts[:, :3] *= start_scale
    s = sim.reset(starts)
    axis = None if cfg.strategy_axis is None else tuple(cfg.strategy_axis)
    target = starts.clone()
    out = []
    for k in range(frames):
        # pushed into contact and wiggled there, as a skill would; the held part's target sinks towards the goal
        f = push_wrench(s.x, 20.0, axis, 2e4, tuple(cfg.aim_point)) + wiggle_torque(sim.time, B, 0.5, 2.0)
        if coupled:
            # the target sinks towards the goal and turns about z (4 mrad per frame): samples also reach
            # contact by the rotation alone, which the bounds must account for
            target[:, :3] = target[:, :3] * 0.98
            target[:, 3:] = quat_mul(YAW, target[:, 3:])
            s = sim.step(torch.zeros(B, 6), target, torch.zeros(B, 6))
        else:
            s = sim.step(f)
        if k == 60:  # a reset mid-run restarts a world's cache and bounds
            s = sim.reset(starts[:3], worlds=[0, 5, 9])
        out.append(torch.cat([s.x, s.x_dot, s.contact_wrench, s.coupling_wrench, s.max_depth[:, None],
                              s.contacts[:, None].float(), s.status[:, None].float()], dim=1))
    return out, sim


# the satellite cube starts 0.4 m before its rack: 5 % of that reaches contact within the run
@pytest.mark.parametrize("name, start_scale", [("peg_in_hole", 1.0), ("toy_brick", 1.0), ("satellite_cube", 0.05),
                                               ("mesh_pair", 1.0)])
def test_clearance_bounds_change_nothing(name, start_scale):
    task = task_from_config(name)
    cfg = OmegaConf.load(CONFIGS / f"{name}.yaml")
    for coupled in (False, True):
        plain, _ = _trajectory(task, cfg, start_scale, False, coupled)
        bounded, sim = _trajectory(task, cfg, start_scale, True, coupled)
        assert any(bool((row[:, -2] > 0).any()) for row in plain)  # it reached contact
        for k, (a, b) in enumerate(zip(plain, bounded)):
            assert torch.equal(a, b), f"{name} coupled={coupled}: frame {k} differs"
        # the bounds were kept where the SDFs allow them (boxes and cylinders; the mesh pair has none)
        kept = bool(sim._clearance.numpy().any())
        assert kept == bool(task.active.primitives or task.passive.primitives), name
