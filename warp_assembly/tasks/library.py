"""The task library: peg-in-hole, the thesis' toy brick, the satellite cube, and any mesh pair.

Each builder returns an ``AssemblyTask`` whose parts are already in the frames of section 3.2.3
(passive in O, active in A). ``make_task(name, **kwargs)`` is the one entry the configs use.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import trimesh

from warp_assembly.geometry.parts import Part, Primitive
from warp_assembly.sim.params import SimParams
from warp_assembly.tasks.base import AssemblyTask, StartSampler

# IndustReal peg/hole sizes (diameter or side of peg, of hole) in m
INDUSTREAL_SIZES = {
    "8mm": (0.007986, 0.0081),
    "12mm": (0.011983, 0.0122),
    "16mm": (0.015983, 0.0165),
}


def _check_clearance(clearance: float) -> None:
    if not np.isfinite(clearance) or clearance <= 0.0:
        raise ValueError(f"clearance must be > 0 m (a part cannot be assembled into a hole it does not fit), got {clearance}")


def peg_in_hole(
    shape: str = "round",
    size: str | None = "8mm",
    peg_width: float = 0.008,
    clearance: float = 1.0e-4,
    peg_length: float = 0.03,
    hole_depth: float = 0.02,
    plate_width: float = 0.04,
    spacing: float = 0.001,
    face_spacing: float = 0.003,
    sim: dict | None = None,
    start: dict | None = None,
) -> AssemblyTask:
    """A round or square peg into a blind hole along -z.

    ``size`` picks an IndustReal pair (peg and hole width, overriding ``peg_width``/``clearance``);
    ``size=None`` uses ``peg_width`` and the diametral ``clearance`` (m). A is at the peg's centre;
    at the goal the peg's bottom rests on the hole's bottom (a hard stop at ``x = 0``). Edges (rims)
    carry samples every ``spacing / 2``, faces every ``face_spacing``: the contacts that matter here
    (rim on wall, two-point jams, rim on bottom) are edge contacts, and sparse face samples halve the cost.
    """
    if shape not in ("round", "square"):
        raise ValueError(f"peg shape must be 'round' or 'square', got {shape!r}")
    if size is not None:
        if size not in INDUSTREAL_SIZES:
            raise ValueError(f"unknown IndustReal size {size!r}; choose one of {sorted(INDUSTREAL_SIZES)} or None")
        peg_width, hole_width = INDUSTREAL_SIZES[size]
        clearance = hole_width - peg_width
    _check_clearance(clearance)
    hole_width = peg_width + clearance
    plate_t = hole_depth + 0.005
    # the cutter pokes 1 mm above the plate so the CSG has no coplanar faces
    cut_len = hole_depth + 0.001
    cut_z = -hole_depth + cut_len / 2
    plate = Primitive("box", (plate_width, plate_width, plate_t), (0.0, 0.0, -plate_t / 2))
    if shape == "round":
        cutter = Primitive("cylinder", (hole_width / 2, cut_len), (0.0, 0.0, cut_z), op="subtract")
        peg = Primitive("cylinder", (peg_width / 2, peg_length), (0.0, 0.0, peg_length / 2 - hole_depth))
    else:
        cutter = Primitive("box", (hole_width, hole_width, cut_len), (0.0, 0.0, cut_z), op="subtract")
        peg = Primitive("box", (peg_width, peg_width, peg_length), (0.0, 0.0, peg_length / 2 - hole_depth))
    # A at the middle of the peg, so grasp and centre of mass coincide
    peg = replace(peg, pos=(0.0, 0.0, 0.0))
    offset = peg_length / 2 - hole_depth  # goal position of the peg's centre in the plate frame
    plate = replace(plate, pos=(0.0, 0.0, plate.pos[2] - offset))
    cutter = replace(cutter, pos=(0.0, 0.0, cutter.pos[2] - offset))
    passive = Part.from_primitives("plate", [plate, cutter], spacing, face_spacing)
    active = Part.from_primitives("peg", [peg], spacing, face_spacing)
    entry = hole_depth  # z of A when the peg's bottom is at the hole's entry
    sampler = StartSampler(nominal=(0.0, 0.0, entry + 0.002), position_range=(0.001, 0.001, 0.0015),
                           tilt_max=math.radians(4.0), yaw_max=math.radians(10.0))
    if start:
        sampler = replace(sampler, **start)
    return AssemblyTask(
        name="peg_in_hole", passive=passive, active=active, sim_params=SimParams(**(sim or {})), start=sampler,
        info={"shape": shape, "peg_width": peg_width, "clearance": clearance, "hole_depth": hole_depth,
              "entry_z": entry},
    )


def toy_brick(clearance: float = 2.0e-4, spacing: float = 0.0015, face_spacing: float = 0.004,
              sim: dict | None = None, start: dict | None = None) -> AssemblyTask:
    """The thesis' toy assembly (Fig. 3.1/3.2/3.7): a block with a tongue into a pocket under a lip.

    The pocket is closed by side walls (y), a back wall with an overhanging lip (x < 0) and a low front
    wall (x > 0). The active block's tongue must go under the lip while its rear still has to clear the
    front wall, which only works tilted nose-down (about y, between about 2.5 and 14 degrees); then it
    rotates flat, drops into the pocket (``clearance`` m in y) and slides back until the tongue meets the
    back wall (the goal, a hard stop). Pushing straight from the typical start (behind and above the
    pocket, as in Fig. 3.12's ``x = [35 mm, 0, 10 mm]``) jams on the front wall or on the lip.
    """
    _check_clearance(clearance)
    c = clearance
    mm = 1e-3
    w = 30 * mm  # pocket width in y
    slack = 2 * mm  # room in front of the body once seated, for the final drop
    passive_prims = [
        Primitive("box", (60 * mm, 42 * mm, 8 * mm), (2 * mm, 0.0, -9 * mm)),  # floor, top at z = -5 mm
        Primitive("box", (7 * mm, 42 * mm, 13 * mm), (-21.5 * mm - c / 2, 0.0, 1.5 * mm)),  # back wall, face x = -18
        Primitive("box", (6 * mm, 42 * mm, 7 * mm), (-15 * mm - c / 2, 0.0, 4.5 * mm)),  # lip over x in [-18, -12], z in [1, 8]
        Primitive("box", (60 * mm, 6 * mm, 8 * mm), (2 * mm, (w / 2 + 3 * mm + c / 2), -1 * mm)),  # side wall +y
        Primitive("box", (60 * mm, 6 * mm, 8 * mm), (2 * mm, -(w / 2 + 3 * mm + c / 2), -1 * mm)),  # side wall -y
        Primitive("box", (6 * mm, 42 * mm, 3 * mm), (15 * mm + slack, 0.0, -3.5 * mm)),  # front wall, z in [-5, -2]
    ]
    width = w - c
    active_prims = [
        Primitive("box", (24 * mm, width, 10 * mm), (0.0, 0.0, 0.0)),  # body x in [-12, 12], z in [-5, 5]
        Primitive("box", (6 * mm, width, 4 * mm), (-15 * mm, 0.0, -3 * mm)),  # tongue, top at z = -1 mm
    ]
    passive = Part.from_primitives("brick_base", passive_prims, spacing, face_spacing)
    active = Part.from_primitives("brick_top", active_prims, spacing, face_spacing)
    sampler = StartSampler(nominal=(0.035, 0.0, 0.010), position_range=(0.006, 0.003, 0.003),
                           tilt_max=math.radians(12.0), tilt_min=0.0, yaw_max=math.radians(6.0))
    if start:
        sampler = replace(sampler, **start)
    return AssemblyTask(
        name="toy_brick", passive=passive, active=active, sim_params=SimParams(**(sim or {})), start=sampler,
        insertion_axis=(-1.0, 0.0, 0.0), info={"clearance": clearance},
    )


def satellite_cube(clearance: float = 4.0e-3, spacing: float = 0.02, face_spacing: float = 0.05,
                   sim: dict | None = None, start: dict | None = None) -> AssemblyTask:
    """Section 5.3.1: a 400 mm cube into the middle slot of a rack of five blocks, along -x.

    The rack: blocks left (+y), right (-y), below (-z), above (+z) and behind (-x) the slot, each with a
    4 mm thick round interface plate (r = 100 mm) on its face towards the slot; the inserted cube carries
    plates on its own faces. ``clearance`` (m) is the final lateral gap between facing plates; the goal is
    seated against the back block's plate.
    """
    _check_clearance(clearance)
    L = 0.4
    t = 0.004
    rp = 0.1
    # neighbour face distance from the slot centre: lateral clearance, the back block is the seat (goal)
    half = {1: L / 2 + 2 * t + clearance, 2: L / 2 + 2 * t + clearance, 0: L / 2 + 2 * t}
    passive_prims = []
    for axis, sign in [(1, 1), (1, -1), (2, -1), (2, 1), (0, -1)]:
        pos = [0.0, 0.0, 0.0]
        pos[axis] = sign * (half[axis] + L / 2)
        passive_prims.append(Primitive("box", (L, L, L), tuple(pos)))
    for axis, sign in [(1, 1), (1, -1), (2, -1), (2, 1), (0, -1)]:
        pos = [0.0, 0.0, 0.0]
        pos[axis] = sign * (half[axis] - t / 2)
        passive_prims.append(Primitive("cylinder", (rp, t), tuple(pos), _axis_quat(axis)))
    active_prims = [Primitive("box", (L, L, L))]
    for axis, sign in [(1, 1), (1, -1), (2, -1), (2, 1), (0, -1)]:
        pos = [0.0, 0.0, 0.0]
        pos[axis] = sign * (L / 2 + t / 2)
        active_prims.append(Primitive("cylinder", (rp, t), tuple(pos), _axis_quat(axis)))
    passive = Part.from_primitives("rack", passive_prims, spacing, face_spacing)
    active = Part.from_primitives("cube", active_prims, spacing, face_spacing)
    params = dict(mass=10.0, inertia=(0.27, 0.27, 0.27), d_lin=2000.0, d_rot=300.0, k_p=1.0e5,
                  max_penetration=0.01, success_tolerance=0.002)
    params.update(sim or {})
    # the cube's front face 5-35 mm before the slot's mouth (x = 200 mm), off-centre and tilted
    sampler = StartSampler(nominal=(0.42, 0.0, 0.0), position_range=(0.015, 0.01, 0.01),
                           tilt_max=math.radians(4.0), yaw_max=math.radians(4.0))
    if start:
        sampler = replace(sampler, **start)
    return AssemblyTask(
        name="satellite_cube", passive=passive, active=active, sim_params=SimParams(**params), start=sampler,
        force_limit=100.0, torque_limit=20.0, insertion_axis=(-1.0, 0.0, 0.0), info={"clearance": clearance},
    )


def mesh_pair(passive_mesh: str, active_mesh: str, goal_pose=(0, 0, 0, 1, 0, 0, 0), grasp_point=(0, 0, 0),
              scale: float = 1.0, spacing: float = 0.001, grid_resolution: float = 5e-4,
              contact_sdf: str = "mesh", sim: dict | None = None, start: dict | None = None) -> AssemblyTask:
    """Any two CAD meshes (STL/OBJ/PLY): ``goal_pose`` is the pose ``[x, y, z, qw, qx, qy, qz]`` of the active
    mesh's frame in the passive mesh's frame when assembled; ``grasp_point`` (3,) m in the active mesh's
    frame is A's origin (the centre of mass of section 3.2.3). ``assets:NAME`` names a shipped mesh."""
    goal = np.asarray(goal_pose, dtype=np.float64)
    if goal.shape != (7,) or not np.isclose(np.linalg.norm(goal[3:]), 1.0, atol=1e-6):
        raise ValueError(f"goal_pose must be [x, y, z, qw, qx, qy, qz] with a unit quaternion, got {goal_pose}")
    T_goal = trimesh.transformations.quaternion_matrix(goal[3:])
    T_goal[:3, 3] = goal[:3] * scale
    T_grasp = np.eye(4)
    T_grasp[:3, 3] = np.asarray(grasp_point, dtype=np.float64) * scale
    T_O_passive = np.linalg.inv(T_goal @ T_grasp)  # passive mesh frame expressed in O
    T_A_active = np.linalg.inv(T_grasp)
    passive_mesh, active_mesh = asset_path(passive_mesh), asset_path(active_mesh)
    passive = Part.from_mesh_file("passive", passive_mesh, spacing, grid_resolution, scale, contact_sdf=contact_sdf)
    active = Part.from_mesh_file("active", active_mesh, spacing, grid_resolution, scale, contact_sdf=contact_sdf)
    passive = _transformed(passive, T_O_passive)
    active = _transformed(active, T_A_active)
    # a default approach along +z from above the goal; real pairs set `start` (nominal, ranges) in their config
    extent = float(np.max(active.mesh.extents))
    sampler = StartSampler(nominal=(0.0, 0.0, 0.5 * extent), position_range=(0.01 * extent,) * 3,
                           tilt_max=math.radians(2.0))
    if start:
        sampler = replace(sampler, **start)
    return AssemblyTask(name="mesh_pair", passive=passive, active=active, sim_params=SimParams(**(sim or {})),
                        start=sampler, info={"passive_mesh": passive_mesh, "active_mesh": active_mesh})


def asset_path(path: str) -> str:
    """Resolve ``assets:NAME`` to the mesh shipped in ``warp_assembly/assets``; other paths pass through."""
    if path.startswith("assets:"):
        return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "assets", path[len("assets:"):])
    return path


def _transformed(part: Part, T: np.ndarray) -> Part:
    mesh = part.mesh.copy()
    mesh.apply_transform(T)
    rebuilt = Part(name=part.name, mesh=mesh, grid_resolution=part.grid_resolution, contact_sdf=part.contact_sdf)
    rebuilt.surface_points = trimesh.transform_points(part.surface_points, T)
    rebuilt.edge_points = trimesh.transform_points(part.edge_points, T)
    return rebuilt


def _axis_quat(axis: int) -> tuple:
    """Quaternion turning a cylinder's local z onto world axis ``axis``."""
    s = math.sqrt(0.5)
    return {0: (s, 0.0, s, 0.0), 1: (s, -s, 0.0, 0.0), 2: (1.0, 0.0, 0.0, 0.0)}[axis]


TASKS = {"peg_in_hole": peg_in_hole, "toy_brick": toy_brick, "satellite_cube": satellite_cube, "mesh_pair": mesh_pair}


def make_task(name: str, **kwargs) -> AssemblyTask:
    """Build a task by name (``peg_in_hole``, ``toy_brick``, ``satellite_cube``, ``mesh_pair``)."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; choose one of {sorted(TASKS)}")
    return TASKS[name](**kwargs)
