"""Exact-geometry oracle (issue 10): recorded trajectories checked frame by frame against an independent
penetration depth of the posed meshes (manifold3d intersection, trimesh distances), for every shipped task
and for mesh pairs built here; and the flag for a contact found deeper than the motion allows."""

import math

import numpy as np
import pytest
import torch
import trimesh
import warp as wp
from omegaconf import OmegaConf

from assembly_common.pose import quat_from_rotvec
from warp_assembly.sim import AssemblySim
from warp_assembly.tasks.library import make_task

# deepest penetration allowed: a few times one sample carrying the whole push, F / k_p (the stiffness bound)
FEW = 3.0


def penetration_depth(passive: trimesh.Trimesh, active: trimesh.Trimesh, pose: np.ndarray) -> float:
    """m: how deep one part's surface reaches into the other, from the exact intersection of the posed solids
    (manifold3d). Its boundary is made of both parts' surfaces, each point at its depth in the other part (0 in
    its own), so the largest of the two distances over that boundary is the depth; the maximum lies on the
    intersection's edges (a corner, or the middle of an edge in an edge-edge wedge) or, rarely, on a face:
    both are sampled densely and measured with trimesh's exact closest points."""
    T = trimesh.transformations.quaternion_matrix(pose[3:])
    T[:3, 3] = pose[:3]
    posed = active.copy()
    posed.apply_transform(T)
    inter = trimesh.boolean.intersection([passive, posed], engine="manifold")
    if inter.is_empty or len(inter.vertices) == 0:
        return 0.0
    e = inter.vertices[inter.edges_unique]
    t = np.linspace(0.0, 1.0, 17)[None, :, None]
    pts = (e[:, :1] + t * (e[:, 1:] - e[:, :1])).reshape(-1, 3)
    pts = np.concatenate([pts, trimesh.sample.sample_surface(inter, 200, seed=0)[0]])
    d_p = trimesh.proximity.closest_point(passive, pts)[1]
    d_a = trimesh.proximity.closest_point(posed, pts)[1]
    return float(np.maximum(d_p, d_a).max())


def record(task, starts: torch.Tensor, f_h: torch.Tensor, frames: int, every: int):
    """Run ``frames`` frames under the constant wrench ``f_h`` (B, 6); poses (K, B, 7) every ``every`` frames."""
    sim = AssemblySim(task, len(starts), threads=1)
    sim.reset(starts)
    out = []
    for k in range(frames):
        s = sim.step(f_h)
        if (k + 1) % every == 0:
            out.append(s.x.numpy().astype(np.float64))
    return np.stack(out), sim


def oracle_worst(task, poses: np.ndarray) -> np.ndarray:
    """(B,) m: the deepest exact penetration of each world over the recorded poses (K, B, 7)."""
    return np.array([max(penetration_depth(task.passive.mesh, task.active.mesh, poses[k, b]) for k in range(len(poses)))
                     for b in range(poses.shape[1])])


def tilted(z: float, tilts_deg, axis=(1.0, 0.0, 0.0)) -> torch.Tensor:
    rv = torch.tensor([[a * math.radians(t) for a in axis] for t in tilts_deg], dtype=torch.float64)
    q = quat_from_rotvec(rv).float()
    return torch.cat([torch.tensor([[0.0, 0.0, z]]).expand(len(tilts_deg), 3), q], 1)


def prism_pair(tmp_path, sections: int, clearance: float, circumradius: float = 0.006):
    """A prism peg (``sections`` sides, 30 mm long) and its blind hole (15 mm deep, ``clearance`` across flats),
    both from ``trimesh.creation.cylinder`` and a manifold difference, as the issue's hexagon."""
    peg = trimesh.creation.cylinder(radius=circumradius, height=0.03, sections=sections)
    grow = clearance / 2 / math.cos(math.pi / sections)  # across flats, in circumradius
    cut = trimesh.creation.cylinder(radius=circumradius + grow, height=0.017, sections=sections)
    cut.apply_translation((0.0, 0.0, 0.0085 - 0.015))  # floor 15 mm below the plate's top (z = 0), pokes 2 mm out
    plate = trimesh.creation.box(extents=(0.04, 0.04, 0.02))
    plate.apply_translation((0.0, 0.0, -0.01))
    hole = plate.difference(cut, engine="manifold")
    hole.apply_translation((0.0, 0.0, 0.015 - 0.015))
    pp, pa = tmp_path / f"hole{sections}_{clearance}.stl", tmp_path / f"peg{sections}.stl"
    hole.export(pp)
    peg.export(pa)
    # the peg's centre 15 mm above its bottom: seated when the centre is at z = 0
    return make_task("mesh_pair", passive_mesh=str(pp), active_mesh=str(pa), goal_pose=(0, 0, 0, 1, 0, 0, 0),
                     grid_resolution=5e-4)


@pytest.mark.parametrize("sections,clearance", [(6, 2e-4), (4, 1e-4), (3, 5e-4), (24, 1e-4)])
def test_generated_mesh_pairs_stay_within_the_stiffness_bound(tmp_path, sections, clearance):
    task = prism_pair(tmp_path, sections, clearance)
    tilts = [0.0, 3.0, 6.0, 10.0, 6.0, 10.0]
    pushes = [34.0, 20.0, 20.0, 20.0, 34.0, 34.0]
    # bottom 2 mm above the plate, off-centre so tilted corners land on the rim and on the plate
    starts = tilted(0.017, tilts)
    starts[:, 1] = torch.tensor([0.0, 0.0005, 0.0, 0.001, 0.002, 0.0])
    f = torch.zeros(len(tilts), 6)
    f[:, 2] = -torch.tensor(pushes)
    poses, sim = record(task, starts, f, frames=100, every=5)
    assert sim.unstable() == {}
    worst = oracle_worst(task, poses)
    bound = FEW * torch.tensor(pushes).numpy() / task.sim_params.k_p
    assert (worst <= bound).all(), f"exact penetration {worst} m exceeds {bound} m"


def test_issue_square_peg_meshes_match_the_analytic_task(tmp_path):
    # the issue's case: the analytic 12 mm square peg's own meshes as a mesh pair, 6 deg tilt, 20 N push
    # (1.25 mm deep before the fix, against 0.04 mm for the analytic task)
    ana = make_task("peg_in_hole", shape="square", size=None, peg_width=0.012, clearance=2e-4)
    ana.passive.mesh.export(tmp_path / "h.stl")
    ana.active.mesh.export(tmp_path / "p.stl")
    starts = tilted(0.022, [6.0])
    f = torch.zeros(1, 6)
    f[0, 2] = -20.0
    for res in (5e-4, 3e-4, 2.5e-4):  # 2.5e-4 could not be built as a dense grid
        task = make_task("mesh_pair", passive_mesh=str(tmp_path / "h.stl"), active_mesh=str(tmp_path / "p.stl"),
                         grid_resolution=res)
        poses, sim = record(task, starts, f, frames=100, every=4)
        assert sim.unstable() == {}
        assert oracle_worst(task, poses).max() < FEW * 20.0 / task.sim_params.k_p
    ref, _ = record(ana, starts, f, frames=100, every=100)
    assert np.abs(poses[-1, 0, :3] - ref[-1, 0, :3]).max() < 2e-5  # the same rest pose as the analytic peg


SHIPPED = ["peg_in_hole", "toy_brick", "satellite_cube", "mesh_pair"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_tasks_stay_within_the_stiffness_bound(name):
    cfg = OmegaConf.load(f"configs/task/{name}.yaml")
    task = make_task(cfg.name, **OmegaConf.to_container(cfg.kwargs, resolve=True))
    B = 4
    starts = task.sample_start_poses(B, torch.Generator().manual_seed(1))
    axis = torch.tensor(task.insertion_axis, dtype=torch.float32)
    f = torch.zeros(B, 6)
    push = task.force_limit * torch.tensor([1.0, 0.6, 0.6, 0.3])  # up to the teach device's limit
    f[:, :3] = push[:, None] * axis
    f[1:, 3] = 0.1 * task.torque_limit * torch.tensor([1.0, -1.0, 0.5])  # and a tilting torque
    poses, sim = record(task, starts, f, frames=100, every=10)
    assert sim.unstable() == {}
    worst = oracle_worst(task, poses)
    assert (worst <= FEW * push.numpy() / task.sim_params.k_p + 2e-5).all(), worst


def test_contact_found_deeper_than_the_motion_allows_is_flagged():
    task = make_task("peg_in_hole", shape="square", size=None, peg_width=0.012, clearance=2e-4)
    sim = AssemblySim(task, 4, threads=1)
    starts = tilted(0.03, [0.0] * 4)
    starts[:, 0] = 0.012  # beside the hole, over the plate (its top at z = 5 mm)
    starts[:, 2] = 0.02 + 1e-5  # the peg's bottom 10 um above it
    starts[3, 2] = 0.02 - 3e-4  # world 3 starts 0.3 mm inside: its own start, not a jump
    sim.reset(starts)
    sim.step(torch.zeros(4, 6))
    # a missed contact, injected: worlds 1 and 2 are moved into the plate without the motion that gets there
    body_q = wp.to_torch(sim._body_q)
    body_q[1, 2] -= 6e-5
    body_q[2, 2] -= 5e-4
    s = sim.step(torch.zeros(4, 6))
    assert sim.unstable() == {1: "depth_jump", 2: "depth_jump"}
    assert abs(float(s.max_depth[2]) - 4.9e-4) < 2e-5  # reported: how deep it was found
    # a fast but honest approach is no jump: world 0 pushed down at the teach device's limit
    f = torch.zeros(4, 6)
    f[0, 2] = -task.force_limit
    for _ in range(50):
        sim.step(f)
    assert 0 not in sim.unstable() and 3 not in sim.unstable()
