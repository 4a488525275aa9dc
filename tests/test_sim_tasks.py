"""Per-task behaviour: aligned insertion succeeds, tilted pure pushing jams, wiggling frees it."""

import math
import os

import numpy as np
import pytest
import torch

from assembly_common.pose import quat_from_rotvec
from warp_assembly.sim import AssemblySim
from warp_assembly.tasks.library import make_task

ASSETS = os.path.join(os.path.dirname(__file__), "..", "warp_assembly", "assets")


def pose(pos, rotvec=(0.0, 0.0, 0.0)):
    q = quat_from_rotvec(torch.tensor([rotvec], dtype=torch.float64))[0]
    return torch.cat([torch.tensor(pos, dtype=torch.float64), q]).float()


def run(task, starts, wrench_fn, frames, device):
    sim = AssemblySim(task, len(starts), device=device)
    sim.reset(torch.stack(starts))
    for i in range(frames):
        s = sim.step(wrench_fn(i * sim.params.frame_dt, len(starts)))
    assert sim.unstable() == {}
    return sim, s


def constant(f):
    return lambda t, n: torch.tensor([f], dtype=torch.float32).expand(n, 6)


@pytest.fixture(scope="module", params=["round", "square"])
def peg(request):
    return make_task("peg_in_hole", shape=request.param, size=None, peg_width=0.008, clearance=1e-4)


def test_peg_aligned_push_reaches_goal(peg, device):
    z0 = peg.info["entry_z"] + 0.002
    sim, _ = run(peg, [pose((0, 0, z0))], constant([0, 0, -20.0, 0, 0, 0]), 300, device)
    assert sim.success().all()


def test_peg_tilted_push_jams_and_wiggle_frees_it(peg, device):
    """5 deg tilt, 0.1 mm clearance: two-point contact predicts a jam after about (D + c - D cos) / sin = 1.5 mm."""
    z0 = peg.info["entry_z"] + 0.0003
    start = pose((0.0012, 0.0, z0), (0.0, math.radians(5.0), 0.0))
    assert peg.start_is_free(start[None].numpy()).all()

    def wiggle(t, n):
        f = torch.zeros(n, 6)
        f[:, 2] = -20.0
        f[1:, 4] = 1.0 * math.sin(2 * math.pi * 2.0 * t)  # 1 N m, 2 Hz about the tilt axis
        return f

    sim, s = run(peg, [start, start], wiggle, 1500, device)
    depth = peg.info["entry_z"] - s.x[:, 2].cpu()
    assert 0.5e-3 < depth[0] < 4e-3, "pure push must stall a few mm deep"
    speed = s.x_dot[0, 2].abs().item()
    assert speed < 2e-5, f"jammed peg must not creep (got {speed * 1e6:.1f} um/s)"
    assert depth[1] > depth[0] + 1e-3, "push + wiggle must progress further than pure push"
    if peg.info["shape"] == "round":
        assert sim.success()[1]


def test_toy_brick_straight_push_jams_and_human_strategy_succeeds(device):
    task = make_task("toy_brick")
    start = pose((0.035, 0.0, 0.010))

    def straight(t, n):
        return torch.tensor([[-20.0, 0.0, -10.0, 0, 0, 0]]).expand(n, 6)

    sim, s = run(task, [start], straight, 800, device)
    assert not sim.success().any()
    assert s.x[0, :3].norm() > 3e-3

    # a person's plan: tilt nose-down (about -y), slide the tongue under the lip, flatten and drop, slide back
    sim = AssemblySim(task, 1, device=device)
    s = sim.reset(start[None])
    phase = 0
    for _ in range(2500):
        x = s.x[0].cpu()
        tilt = 2 * math.atan2(float(x[5]), float(x[3]))  # rotation about y
        if phase == 0 and x[0] < 1.5e-3:
            phase = 1
        if phase == 1 and x[2] < 3e-4 and abs(tilt) < 0.01:
            phase = 2
        f = torch.zeros(1, 6)
        f[0, 1] = -2000 * float(x[1])
        if phase == 0:
            f[0, 0], f[0, 2] = -15.0, (-8.0 if x[2] > 0 else 0.0)
            f[0, 4] = max(-3.4, min(3.4, -20.0 * (tilt + 0.15)))
        elif phase == 1:
            f[0, 0], f[0, 2] = -5.0, -15.0
            f[0, 4] = max(-3.4, min(3.4, -20.0 * tilt))
        else:
            f[0, 0], f[0, 2] = -15.0, -8.0
            f[0, 4] = max(-3.4, min(3.4, -20.0 * tilt))
        s = sim.step(f)
        if sim.success().all():
            break
    assert sim.success().all()


def test_satellite_cube_aligned_insertion(device):
    task = make_task("satellite_cube")
    sim, _ = run(task, [pose((0.08, 0.0, 0.0))], constant([-80.0, 0, 0, 0, 0, 0]), 260, device)
    assert sim.success().all()


def test_satellite_plate_catches_a_tilted_cube(device):
    task = make_task("satellite_cube")
    start = pose((0.10, 0.0, 0.0), (0.0, 0.0, math.radians(3.0)))
    sim, s = run(task, [start], constant([-80.0, 0, 0, 0, 0, 0]), 300, device)
    assert not sim.success().any()


def test_mesh_pair_keyed_shaft(device):
    task = make_task("mesh_pair", passive_mesh=os.path.join(ASSETS, "keyed_hub.stl"),
                     active_mesh=os.path.join(ASSETS, "keyed_shaft.stl"), grid_resolution=4e-4)
    aligned = pose((0.0, 0.0, 0.014))
    turned = pose((0.0, 0.0, 0.014), (0.0, 0.0, 0.15))
    sim, s = run(task, [aligned, turned], constant([0, 0, -10.0, 0, 0, 0]), 400, device)
    assert sim.success().tolist() == [True, False]  # the key stops a shaft turned off its keyway


def test_start_sampler_is_seeded_and_collision_free():
    task = make_task("toy_brick")
    a = task.sample_start_poses(16, torch.Generator().manual_seed(5))
    b = task.sample_start_poses(16, torch.Generator().manual_seed(5))
    assert torch.equal(a, b)
    assert task.start_is_free(a.numpy()).all()
    assert torch.allclose(a[:, 3:].norm(dim=1), torch.ones(16), atol=1e-6)
    assert (np.abs(a[:, 0].numpy() - 0.035) <= 0.006 + 1e-6).all()


def test_success_needs_position_orientation_and_a_stable_world(device):
    """``success()`` on poses placed by hand (no stepping): within 0.5 mm *and* 2 deg of the goal, not flagged.
    A part at the goal position but turned (about a generic axis, or about the peg's own axis) is no success."""
    task = make_task("peg_in_hole")
    prm = task.sim_params
    assert prm.success_tolerance == pytest.approx(5e-4) and prm.success_angle == pytest.approx(math.radians(2.0))
    axis = np.array([0.36, -0.48, 0.8])
    turned = lambda deg: tuple(math.radians(deg) * axis)  # noqa: E731
    cases = [  # (pose, success)
        (pose((0.0, 0.0, 0.0)), True),
        (pose((0.0, 0.0, 0.0), turned(1.8)), True),
        (pose((0.0, 0.0, 0.0), turned(2.2)), False),
        (pose((0.0, 0.0, 0.0), turned(-2.2)), False),
        (pose((0.0, 0.0, 0.0), (0.0, 0.0, math.radians(30.0))), False),  # about the peg's own axis
        (pose((0.0, 0.0, 0.0), (math.pi, 0.0, 0.0)), False),  # upside down at the goal
        (pose((3e-4, -3e-4, 2e-4), turned(1.8)), True),  # 0.47 mm and 1.8 deg
        (pose((3e-4, -3e-4, 3e-4), (0.0, 0.0, 0.0)), False),  # 0.52 mm
        (pose((0.0, 0.0, 0.0)), False),  # flagged below
    ]
    flip = pose((0.0, 0.0, 0.0), turned(1.8))
    flip[3:] = -flip[3:]  # -q: the same 1.8 deg rotation
    cases.append((flip, True))
    sim = AssemblySim(task, len(cases), device=device)
    sim.reset(torch.stack([c[0] for c in cases]))
    sim.flag([8], "speed")
    assert sim.success().cpu().tolist() == [c[1] for c in cases]
    torch.testing.assert_close(sim.orientation_error()[:3].cpu(), torch.tensor([0.0, math.radians(1.8), math.radians(2.2)]),
                               atol=1e-5, rtol=0)
