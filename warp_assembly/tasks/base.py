"""An assembly task: two parts in the frames of section 3.2.3 and a sampler of challenging starts.

Frames: the passive part is expressed in the assembly origin O, the active part in its own frame A
(origin at the chosen centre of mass, where one would grasp it). After a successful assembly A and O
coincide, i.e. the goal is ``x = [0, 0, 0, 1, 0, 0, 0]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from assembly_common.pose import quat_from_rotvec, quat_mul
from warp_assembly.geometry.parts import Part
from warp_assembly.sim.params import SimParams


@dataclass
class StartSampler:
    """Random start poses near first contact (section 3.2.3 "Skill Extraction", Fig. 3.7).

    ``nominal``: (3,) m position of A in O around which starts are drawn; ``position_range``: (3,) m
    half-widths of a uniform box around it; ``tilt_max`` rad: tilt about a random horizontal axis;
    ``yaw_max`` rad: rotation about z; ``tilt_axis``: if given, tilt only about this axis (with random sign).
    """

    nominal: tuple = (0.0, 0.0, 0.0)
    position_range: tuple = (0.0, 0.0, 0.0)
    tilt_max: float = 0.0
    yaw_max: float = 0.0
    tilt_axis: tuple | None = None
    tilt_min: float = 0.0


@dataclass
class AssemblyTask:
    """A pair of parts, their simulator parameters and teach-device bounds.

    ``force_limit`` [N] and ``torque_limit`` [N m] bound ``f_h`` (teach device, section 3.2.3).
    """

    name: str
    passive: Part
    active: Part
    sim_params: SimParams
    start: StartSampler
    force_limit: float = 34.0
    torque_limit: float = 3.4
    insertion_axis: tuple = (0.0, 0.0, -1.0)
    info: dict = field(default_factory=dict)

    def sample_start_poses(self, n: int, generator: torch.Generator, max_tries: int = 20) -> torch.Tensor:
        """``n`` collision-free start poses ``(n, 7)`` [x, y, z, qw, qx, qy, qz] (float32, CPU).

        Candidates whose active part would start inside the passive part are redrawn.
        """
        out = []
        need = n
        for _ in range(max_tries):
            cand = self._draw(2 * need + 8, generator)
            ok = self.start_is_free(cand.numpy())
            out.append(cand[torch.from_numpy(ok)])
            need = n - sum(len(o) for o in out)
            if need <= 0:
                return torch.cat(out)[:n].contiguous()
        raise RuntimeError(f"task {self.name!r}: could not draw {n} collision-free starts; widen the start ranges")

    def _draw(self, n: int, g: torch.Generator) -> torch.Tensor:
        s = self.start
        u = torch.rand(n, 3, generator=g, dtype=torch.float64) * 2 - 1
        pos = torch.tensor(s.nominal, dtype=torch.float64) + u * torch.tensor(s.position_range, dtype=torch.float64)
        if s.tilt_axis is not None:
            axis = torch.tensor(s.tilt_axis, dtype=torch.float64).expand(n, 3)
            sign = torch.where(torch.rand(n, generator=g) < 0.5, -1.0, 1.0).to(torch.float64)[:, None]
            axis = axis * sign
        else:
            phi = torch.rand(n, generator=g, dtype=torch.float64) * 2 * math.pi
            axis = torch.stack([torch.cos(phi), torch.sin(phi), torch.zeros_like(phi)], 1)
        tilt = s.tilt_min + torch.rand(n, 1, generator=g, dtype=torch.float64) * (s.tilt_max - s.tilt_min)
        yaw = (torch.rand(n, 1, generator=g, dtype=torch.float64) * 2 - 1) * s.yaw_max
        q_tilt = quat_from_rotvec(axis * tilt)
        q_yaw = quat_from_rotvec(torch.cat([torch.zeros(n, 2, dtype=torch.float64), yaw], 1))
        q = quat_mul(q_tilt, q_yaw)
        return torch.cat([pos, q], 1).to(torch.float32)

    def start_is_free(self, poses: np.ndarray) -> np.ndarray:
        """(N,) bool: no active sample of the pose ``(N, 7)`` lies inside the passive part."""
        from assembly_common.pose import rotate_np

        pts = np.concatenate([self.active.surface_points, self.active.edge_points])
        world = poses[:, None, :3] + rotate_np(poses[:, None, 3:7], pts[None])
        d = self.passive.sdf(world.reshape(-1, 3)).reshape(len(poses), -1)
        return d.min(axis=1) > 0.0
