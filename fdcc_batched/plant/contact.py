"""Tool-environment contact wrench from ``warp_assembly``'s SDF parts and contact law, one Warp thread per robot.

The environment is a passive :class:`~warp_assembly.geometry.parts.Part` (e.g. a table: one box) placed in
the robot base frame. The tool is a set of sample points fixed in the end-effector frame E. Each point that
penetrates the part's SDF (``sdf_eval_normal``) pushes with ``k d`` along the normal, damped by the normal
part of ``warp_assembly.sim.contact.contact_stiffness``; its tangential part is the regularised Coulomb
friction ``c_t = min(c_stick, mu lambda / |w_t|)``, here with a Stribeck-like ``mu(|w_t|)`` falling from
``mu_static`` to ``mu_kinetic`` so that sticking and slipping differ. The robot arm is kinematic (stiff,
non-back-drivable servos), so the law is evaluated explicitly (``h = 0``) at the measured state.

The structural compliance of robot and sensor, a spring ``k_s`` in series with the surface ``k_env``,
enters quasi-statically as ``k = k_env k_s / (k_env + k_s)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import warp as wp

from warp_assembly.geometry.parts import Part, Primitive
from warp_assembly.geometry.sdf import SdfShape, sdf_eval_normal
from warp_assembly.sim.contact import contact_stiffness


@dataclass(frozen=True)
class SurfaceConfig:
    """A flat, stiff, frictional surface: the top face of a box, in the robot base frame.

    Attributes:
        height: z (m) of the top face in the base frame.
        center / size: box centre ``(x, y)`` (m) and full extents ``(lx, ly, lz)`` (m).
        stiffness: surface stiffness ``k_env`` (N/m).
        series_stiffness: robot + sensor structural stiffness ``k_s`` (N/m), ``inf`` for none.
        damping: normal contact damping (N s/m).
        mu_static / mu_kinetic: friction coefficients; ``stribeck_velocity`` (m/s) blends them.
        stick_damping: tangential damping while sticking (N s/m); ``slip_velocity`` (m/s) its regularisation.
    """

    height: float = 0.0
    center: tuple = (0.8, 0.0)
    size: tuple = (2.0, 2.0, 0.2)
    stiffness: float = 2.0e5
    series_stiffness: float = 5.0e4
    damping: float = 50.0
    mu_static: float = 0.35
    mu_kinetic: float = 0.25
    stribeck_velocity: float = 0.005
    stick_damping: float = 2.0e4
    slip_velocity: float = 1.0e-4

    def __post_init__(self):
        for name in ("stiffness", "series_stiffness", "stick_damping", "slip_velocity", "stribeck_velocity"):
            v = getattr(self, name)
            if not (v > 0 and not math.isnan(v)):
                raise ValueError(f"SurfaceConfig.{name} must be > 0, got {v!r}")
        for name in ("damping", "mu_static", "mu_kinetic"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"SurfaceConfig.{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def effective_stiffness(self) -> float:
        """Surface and structure in series (N/m)."""
        return 1.0 / (1.0 / self.stiffness + 1.0 / self.series_stiffness)

    def part(self) -> Part:
        """The surface as a ``warp_assembly`` part (a box whose top face is at ``height``)."""
        lx, ly, lz = self.size
        box = Primitive("box", (lx, ly, lz), pos=(self.center[0], self.center[1], self.height - lz / 2))
        return Part.from_primitives("surface", [box], spacing=min(lx, ly, lz) / 2)


@wp.kernel
def tool_contact_kernel(
    # Model:
    shape: SdfShape,
    stiffness: wp.array(dtype=float),
    points: wp.array(dtype=wp.vec3),
    damping: float,
    mu_static: float,
    mu_kinetic: float,
    stribeck_velocity: float,
    stick_damping: float,
    slip_velocity: float,
    # Data in:
    p_E_in: wp.array(dtype=wp.vec3),
    R_E_in: wp.array(dtype=wp.mat33),
    v_E_in: wp.array(dtype=wp.vec3),
    w_E_in: wp.array(dtype=wp.vec3),
    # Data out:
    wrench_out: wp.array(dtype=wp.spatial_vector),
    gap_out: wp.array(dtype=float),
):
    """Contact wrench (at E, base axes) and smallest signed gap of each tool's sample points against the surface."""
    b = wp.tid()
    f_sum = wp.vec3()
    t_sum = wp.vec3()
    d_min = float(1.0e6)
    k = stiffness[b]
    for i in range(points.shape[0]):
        r = R_E_in[b] * points[i]
        p = p_E_in[b] + r
        dn = sdf_eval_normal(shape, p, 1.0e-4)
        d = dn[3]
        d_min = wp.min(d_min, d)
        if d < 0.0:
            n = wp.vec3(dn[0], dn[1], dn[2])
            depth = -d
            w = v_E_in[b] + wp.cross(w_E_in[b], r)
            vn = wp.dot(w, n)
            wt = w - vn * n
            mu = mu_kinetic + (mu_static - mu_kinetic) * wp.exp(-wp.length(wt) / stribeck_velocity)
            # ramp_depth = depth: full damping as soon as the point touches (no ramp for a flat face)
            # the tool's velocity is prescribed (h = 0), so its contact-free velocity is w itself
            K = contact_stiffness(depth, n, w, w, 0.0, k, damping, depth, mu, stick_damping, slip_velocity)
            lam = wp.max(k * depth - damping * vn, 0.0)
            f = lam * n - K * wt
            f_sum = f_sum + f
            t_sum = t_sum + wp.cross(r, f)
    wrench_out[b] = wp.spatial_vector(f_sum, t_sum)
    gap_out[b] = d_min


class ToolContact:
    """Contact wrench of ``B`` tools against one surface.

    Args:
        surface: the surface parameters.
        tool_points: ``(K, 3)`` contact sample points of the tool in the end-effector frame E (m).
        device: torch/Warp device.
    """

    def __init__(self, surface: SurfaceConfig, tool_points, device: str | torch.device = "cpu"):
        pts = np.asarray(tool_points, dtype=np.float32).reshape(-1, 3)
        if len(pts) == 0 or not np.all(np.isfinite(pts)):
            raise ValueError(f"tool_points must be (K, 3) finite points in m, got {np.shape(tool_points)}")
        self.surface = surface
        self.device = torch.device(device)
        self._wp = "cpu" if self.device.type == "cpu" else f"cuda:{self.device.index or 0}"
        self._part = surface.part()
        self._shape = self._part.sdf_shape(self._wp)
        self._points = wp.array(pts, dtype=wp.vec3, device=self._wp)

    def wrench(self, T_B_E: torch.Tensor, twist_E: torch.Tensor,
               stiffness: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Wrench ``[f, tau]`` ``(B, 6)`` the surface exerts on the tool (base axes, about E's origin) and the
        smallest signed gap ``(B,)`` (m), from poses ``T_B_E`` ``(B, 4, 4)`` and twists ``[v, omega]`` ``(B, 6)``.

        ``stiffness`` ``(B,)`` (N/m) overrides the surface's series stiffness per robot (stability maps).
        """
        B = T_B_E.shape[0]
        f32 = dict(dtype=torch.float32, device=self.device)
        if stiffness is None:
            stiffness = torch.full((B,), self.surface.effective_stiffness, **f32)
        p = T_B_E[:, :3, 3].to(torch.float32).contiguous()
        R = T_B_E[:, :3, :3].to(torch.float32).contiguous()
        v = twist_E[:, :3].to(torch.float32).contiguous()
        w = twist_E[:, 3:].to(torch.float32).contiguous()
        out = torch.empty(B, 6, **f32)
        gap = torch.empty(B, **f32)
        s = self.surface
        wp.launch(tool_contact_kernel, dim=B, device=self._wp, inputs=[
            self._shape, wp.from_torch(stiffness.to(torch.float32).contiguous()), self._points, s.damping,
            s.mu_static, s.mu_kinetic, s.stribeck_velocity, s.stick_damping, s.slip_velocity,
            wp.from_torch(p, dtype=wp.vec3), wp.from_torch(R, dtype=wp.mat33),
            wp.from_torch(v, dtype=wp.vec3), wp.from_torch(w, dtype=wp.vec3),
        ], outputs=[wp.from_torch(out, dtype=wp.spatial_vector), wp.from_torch(gap)])
        return out.to(T_B_E.dtype), gap.to(T_B_E.dtype)
