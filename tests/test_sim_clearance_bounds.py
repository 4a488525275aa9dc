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
from warp_assembly.geometry.parts import Part, Primitive
from warp_assembly.sim import AssemblySim
from warp_assembly.sim.coupling import CouplingConfig
from warp_assembly.sim.params import SimParams
from warp_assembly.tasks.base import AssemblyTask, StartSampler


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


def test_bounds_when_samples_meet_another_primitive():
    """A block slides along a floor into a step, backs off, is lifted clear, moved aside and brought down and
    into the step again: its front's upper samples, far from the floor, meet the step, which a refresh adds to
    their clusters' masks; bounds made against the floor alone must not skip them (a kernel that kept them across
    that refresh diverged at frame 86), nor after the time away."""
    mm = 1e-3
    floor = Primitive("box", (80 * mm, 40 * mm, 10 * mm), (0.0, 0.0, -5 * mm))
    step = Primitive("box", (10 * mm, 40 * mm, 30 * mm), (20 * mm, 0.0, 15 * mm))
    task = AssemblyTask(name="step", passive=Part.from_primitives("floor_and_step", [floor, step], 1.5 * mm, 4 * mm),
                        active=Part.from_primitives("block", [Primitive("box", (20 * mm, 20 * mm, 10 * mm), (0, 0, 0))],
                                                    1.5 * mm, 4 * mm),
                        sim_params=SimParams(), start=StartSampler())
    B = 8
    starts = torch.tensor([[-15 * mm, 0.0, 5.05 * mm, 1.0, 0.0, 0.0, 0.0]]).repeat(B, 1)
    starts[:, 1] = torch.linspace(-5 * mm, 5 * mm, B)

    def run(bounds: bool) -> list[torch.Tensor]:
        sim = AssemblySim(task, B, threads=1, coupling=CouplingConfig(), clearance_bounds=bounds)
        s = sim.reset(starts)
        target = starts.clone()
        out = []
        for k in range(400):
            if k < 120 or k >= 280:  # slide on the floor into the step's face (x = 15 mm; the block's front x + 10 mm)
                target[:, 0] = torch.clamp(target[:, 0] + 0.25 * mm, max=5.5 * mm)
                target[:, 2] = 4.95 * mm
            elif k < 160:
                target[:, 0] -= 0.5 * mm  # back off
            elif k < 200:
                target[:, 2] += 0.4 * mm  # up, clear of both
            elif k < 240:
                target[:, 1] += 0.2 * mm  # aside, far above
            else:
                target[:, 2] -= 0.4 * mm  # and down again
            s = sim.step(torch.zeros(B, 6), target, torch.zeros(B, 6))
            out.append(torch.cat([s.x, s.x_dot, s.contact_wrench, s.contacts[:, None].float(),
                                  s.status[:, None].float()], dim=1))
        return out

    plain, bounded = run(False), run(True)
    assert bool((plain[100][:, -2] > 0).all()) and bool((plain[-1][:, -1] == 0).all())  # in contact, none flagged
    for k, (a, b) in enumerate(zip(plain, bounded)):
        assert torch.equal(a, b), f"frame {k} differs"

