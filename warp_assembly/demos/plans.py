"""Intent plans: what an operator knows of a task's geometry from looking at it (section 3.2.4).

A person about to assemble two parts has a coarse plan in pose space ("hold it tilted nose-down above
the pocket, slide the tongue under the lip, lay it flat, push it home") and a repertoire of strategies
for when it jams. An :class:`IntentPlan` holds that plan as a few waypoints in O, the tolerances at
which a person would consider a waypoint reached, how imprecisely a person places each one (per trial),
and the axes along which wiggling, tilting and pressing make sense for the task.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

if TYPE_CHECKING:  # warp_assembly.tasks.base imported first closes an import cycle through warp_assembly.sim
    from warp_assembly.tasks.base import AssemblyTask

INF = float("inf")


@dataclass
class IntentPlan:
    """A task's coarse plan of ``W`` waypoints and its strategy axes (all in O, SI units).

    Attributes:
        names: ``W`` waypoint names (for metadata and debugging).
        waypoints: ``(W, 6)`` intent poses ``[p (m), rotation vector (rad)]`` of A in O.
        tolerance: ``(W, 6)`` per-component tolerance at which the waypoint counts as reached;
            ``inf`` where a component does not matter for moving on.
        jitter: ``(W, 6)`` half-width of the uniform per-trial error of where the operator believes
            the waypoint lies (visual imprecision); redrawn when the operator backs off.
        stiffness: ``(W, 6)`` relative servo stiffness per component (compliance a person gives an axis
            once the part is guided, e.g. lateral in a hole).
        tilt_axes: ``(K, 3)`` unit axes (O) about which a tilt search explores.
        tilt_amplitude: rad, typical tilt-search excursion.
        wiggle_axes: ``(M, 3)`` unit torque axes (O) for wiggling; operators prefer different ones.
        press_dirs: ``(P, 3)`` unit force directions (O) for seeking contact with faces and edges.
        scale: m, characteristic length (progress and stall detection).
        rot_scale: m per rad weighting orientation error into progress.
        feel_lin: N s/m, the device "feel" an operator has learned (force per speed; the damping d_lin of
            eq. 3.7 for a practised user).
        feel_rot: N m s/rad, the same for rotations (d_rot).
    """

    names: tuple
    waypoints: torch.Tensor
    tolerance: torch.Tensor
    jitter: torch.Tensor
    stiffness: torch.Tensor
    tilt_axes: torch.Tensor
    tilt_amplitude: float
    wiggle_axes: torch.Tensor
    press_dirs: torch.Tensor
    scale: float
    rot_scale: float
    feel_lin: float
    feel_rot: float

    def __post_init__(self) -> None:
        W = len(self.names)
        for name in ("waypoints", "tolerance", "jitter", "stiffness"):
            t = getattr(self, name)
            if tuple(t.shape) != (W, 6):
                raise ValueError(f"IntentPlan.{name} must have shape ({W}, 6), got {tuple(t.shape)}")
        for name in ("tilt_axes", "wiggle_axes", "press_dirs"):
            t = getattr(self, name)
            if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] < 1:
                raise ValueError(f"IntentPlan.{name} must have shape (K >= 1, 3), got {tuple(t.shape)}")
        if W < 1:
            raise ValueError("an IntentPlan needs at least one waypoint (the goal)")

    @property
    def num_waypoints(self) -> int:
        return len(self.names)

    def to(self, device: str | torch.device) -> IntentPlan:
        """The plan with every tensor on ``device``."""
        kw = {k: (v.to(device) if isinstance(v, torch.Tensor) else v) for k, v in self.__dict__.items()}
        return IntentPlan(**kw)


def _t(rows) -> torch.Tensor:
    return torch.tensor(rows, dtype=torch.float32)


def toy_brick_plan(task: AssemblyTask) -> IntentPlan:
    """The toy brick (Fig. 3.7): align above, hover nose-down past the front wall, slide the tongue under
    the lip, lay flat, push home. Nose-down is a negative rotation about y."""
    mm = 1e-3
    tilt = -0.12
    names = ("align", "hover", "enter", "flatten", "seat")
    waypoints = _t([
        [30 * mm, 0, 10 * mm, 0, tilt, 0],
        [20 * mm, 0, 5.4 * mm, 0, tilt, 0],
        [1.5 * mm, 0, 2.6 * mm, 0, tilt, 0],
        [0.8 * mm, 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0],
    ])
    tolerance = _t([
        [4 * mm, 0.8 * mm, 2 * mm, 0.04, 0.05, 0.03],
        [1.5 * mm, 0.6 * mm, 1.0 * mm, 0.04, 0.05, 0.03],
        [0.7 * mm, INF, INF, INF, INF, INF],
        [INF, INF, 0.5 * mm, 0.03, 0.03, 0.03],
        [0, 0, 0, 0, 0, 0],
    ])
    jitter = _t([
        [3 * mm, 0.5 * mm, 1.5 * mm, 0.01, 0.04, 0.01],
        [2 * mm, 0.3 * mm, 0.4 * mm, 0.01, 0.04, 0.01],
        [0.4 * mm, 0.2 * mm, 0.35 * mm, 0.01, 0.04, 0.01],
        [0.3 * mm, 0.1 * mm, 0.2 * mm, 0.005, 0.01, 0.005],
        [0, 0, 0, 0, 0, 0],
    ])
    stiffness = torch.ones(5, 6)
    return IntentPlan(
        names=names, waypoints=waypoints, tolerance=tolerance, jitter=jitter, stiffness=stiffness,
        tilt_axes=_t([[0, 1, 0], [1, 0, 0]]), tilt_amplitude=0.06,
        wiggle_axes=_t([[0, 0, 1], [1, 0, 0], [0, 1, 0]]),
        press_dirs=_t([[0, 0, -1], [-1, 0, 0], [-0.7071, 0, -0.7071]]),
        scale=10 * mm, rot_scale=10 * mm,
        feel_lin=task.sim_params.d_lin, feel_rot=task.sim_params.d_rot,
    )  # fmt: skip


def generic_plan(task: AssemblyTask) -> IntentPlan:
    """Any task with a straight insertion: align at the start sampler's nominal pose, then push along
    ``task.insertion_axis`` to the goal, laterally compliant once engaged."""
    nominal = torch.tensor(task.start.nominal, dtype=torch.float32)
    reach = float(nominal.norm())
    if reach <= 0:
        raise ValueError(f"task {task.name!r}: the start sampler's nominal position must not be the goal")
    axis = torch.tensor(task.insertion_axis, dtype=torch.float32)
    axis = axis / axis.norm()
    # two unit axes perpendicular to the insertion: lateral directions of tilting and pressing
    helper = torch.tensor([1.0, 0.0, 0.0]) if abs(float(axis[0])) < 0.9 else torch.tensor([0.0, 1.0, 0.0])
    u = torch.linalg.cross(axis, helper)
    u = u / u.norm()
    v = torch.linalg.cross(axis, u)
    precision = max(0.02 * reach, 2e-4)  # how well a person places a part by eye at this scale
    lateral = torch.where(axis.abs() > 0.5, 1.0, 0.25)  # compliant across the insertion once engaged
    names = ("align", "insert")
    waypoints = torch.zeros(2, 6)
    waypoints[0, :3] = nominal
    tolerance = torch.tensor([[precision] * 3 + [0.03] * 3, [0.0] * 6])
    jitter = torch.tensor([[precision] * 3 + [0.01] * 3, [0.3 * precision] * 3 + [0.005] * 3])
    jitter[1, :3] *= 1.0 - axis.abs()
    stiffness = torch.ones(2, 6)
    stiffness[1, :3] = lateral
    return IntentPlan(
        names=names, waypoints=waypoints, tolerance=tolerance, jitter=jitter, stiffness=stiffness,
        tilt_axes=torch.stack([u, v]), tilt_amplitude=math.radians(3.0),
        wiggle_axes=torch.stack([axis, u, v]),
        press_dirs=torch.stack([u, -u, v, -v, axis]),
        scale=max(0.25 * reach, 1e-3), rot_scale=max(0.25 * reach, 1e-3),
        feel_lin=task.sim_params.d_lin, feel_rot=task.sim_params.d_rot,
    )  # fmt: skip


def satellite_cube_plan(task: AssemblyTask) -> IntentPlan:
    """The satellite module (section 5.3.1): a 400 mm cube into the middle slot of a rack along -x.

    What a person sees: the slot's mouth at x = 200 mm (A's origin is the cube's centre), and that the
    interface plates only clear one another (4 mm, about 2 degrees) when the cube is square and centred.
    So: *line up* in front of the mouth (centred within a few mm, square to the slot), *enter* the mouth
    up to where the side plates meet (the body has 12 mm clearance there), keeping it square, then *seat*
    it on the back plate. Searches when a plate catches: yaw/pitch wiggles and tilts of about a degree,
    lateral presses, backing off to the mouth.
    """
    mm = 1e-3
    deg = math.pi / 180.0
    names = ("line_up", "enter", "plates", "seat")
    waypoints = _t([
        [0.47, 0, 0, 0, 0, 0],
        [0.30, 0, 0, 0, 0, 0],
        [0.17, 0, 0, 0, 0, 0],
        [-10 * mm, 0, 0, 0, 0, 0],  # push into the seat: the back plate stops it at x = 0
    ])
    tolerance = _t([
        [25 * mm, 1.5 * mm, 1.5 * mm, 0.7 * deg, 0.7 * deg, 0.7 * deg],
        [30 * mm, 2.0 * mm, 2.0 * mm, 0.8 * deg, 0.8 * deg, 0.8 * deg],
        [30 * mm, INF, INF, INF, INF, INF],
        [0, 0, 0, 0, 0, 0],
    ])
    jitter = _t([
        [10 * mm, 0.8 * mm, 0.8 * mm, 0.25 * deg, 0.25 * deg, 0.25 * deg],
        [10 * mm, 0.6 * mm, 0.6 * mm, 0.2 * deg, 0.2 * deg, 0.2 * deg],
        [10 * mm, 0.5 * mm, 0.5 * mm, 0.2 * deg, 0.2 * deg, 0.2 * deg],
        [2 * mm, 0.3 * mm, 0.3 * mm, 0.1 * deg, 0.1 * deg, 0.1 * deg],
    ])
    # pushing along the slot gently relative to how firmly the cube is kept centred and square: the
    # servo's force is bounded as a whole, so a stiff axial term would starve the lateral correction
    stiffness = _t([
        [1, 1, 1, 1, 1, 1],
        [0.06, 1, 1, 1, 1, 1],
        [0.1, 1, 1, 1, 1, 1],
        [0.3, 1, 1, 1, 1, 1],
    ])
    return IntentPlan(
        names=names, waypoints=waypoints, tolerance=tolerance, jitter=jitter, stiffness=stiffness,
        tilt_axes=_t([[0, 0, 1], [0, 1, 0]]), tilt_amplitude=1.0 * deg,
        wiggle_axes=_t([[0, 0, 1], [0, 1, 0], [1, 0, 0]]),
        press_dirs=_t([[0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [-1, 0, 0]]),
        scale=20 * mm, rot_scale=200 * mm,
        feel_lin=task.sim_params.d_lin, feel_rot=task.sim_params.d_rot,
    )  # fmt: skip


PLANS = {"toy_brick": toy_brick_plan, "satellite_cube": satellite_cube_plan}


def plan_for_task(task: AssemblyTask) -> IntentPlan:
    """The task's intent plan: a hand-made one where the geometry needs it (toy brick), else generic."""
    return PLANS.get(task.name, generic_plan)(task)
