"""A 6-D spring-damper between the active part and a moving target frame, inside the implicit step.

An arm holds the active part at its flange through a gripper and a wrist force-torque sensor. That chain
is a series compliance: the part's frame A is pulled towards the target ``A*`` where the flange would put
it (``T_O_A* = T_O_B T_B_E(q) T_E_A``) with

    f_c = k_lin (p* - p) + c_lin (v* - v),      tau_c = k_rot log(q* q^-1) + c_rot (omega* - omega)

(world axes, about A's origin). Stiff springs are unstable when integrated explicitly at a robot's
rate, so the coupling enters the same linearly implicit step as the contacts: evaluated at the new
state ``p' = p + h v'``, ``q' ≈ exp(h omega') q``, it adds ``(k h + c) I`` to the diagonal blocks of the
6x6 system and ``k e + c u*`` to its right-hand side. The wrench this returns for the new state is what
the flange exerts on the part — the reading of a wrist sensor (what the tool exerts on its surroundings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import warp as wp

from warp_assembly.sim.contact import ImplicitSystem


@wp.struct
class CouplingParams:
    """Stiffness (N/m, N m/rad), damping (N s/m, N m s/rad) and the stretch beyond which a world is
    flagged (m, rad); ``enabled == 0`` turns the coupling off (a free part)."""

    enabled: wp.int32
    k_lin: float
    k_rot: float
    c_lin: float
    c_rot: float
    max_stretch: float
    max_angle: float


@wp.func
def rotation_error(q_target: wp.quat, q: wp.quat) -> wp.vec3:
    """Rotation vector (rad, world axes) of ``q_target q^-1``, the short way round."""
    dq = q_target * wp.quat_inverse(q)
    if dq[3] < 0.0:
        dq = wp.quat(-dq[0], -dq[1], -dq[2], -dq[3])
    s = wp.length(wp.vec3(dq[0], dq[1], dq[2]))
    angle = 2.0 * wp.atan2(s, dq[3])
    # angle / sin(angle/2) -> 2 as the angle vanishes
    k = 2.0
    if s > 1.0e-9:
        k = angle / s
    return wp.vec3(dq[0], dq[1], dq[2]) * k


@wp.func
def add_coupling(sys: ImplicitSystem, c: CouplingParams, h: float, p: wp.vec3, q: wp.quat, p_t: wp.vec3,
                 q_t: wp.quat, v_t: wp.vec3, w_t: wp.vec3) -> ImplicitSystem:
    """``sys`` plus the implicit coupling towards the target pose ``(p_t, q_t)`` moving with ``(v_t, w_t)``."""
    eye = wp.identity(n=3, dtype=float)
    out = ImplicitSystem()
    out.P = sys.P + eye * (c.k_lin * h + c.c_lin)
    out.Q = sys.Q
    out.R = sys.R + eye * (c.k_rot * h + c.c_rot)
    out.b1 = sys.b1 + (p_t - p) * c.k_lin + v_t * c.c_lin
    out.b2 = sys.b2 + rotation_error(q_t, q) * c.k_rot + w_t * c.c_rot
    out.u_free = sys.u_free
    return out


@wp.func
def coupling_wrench(c: CouplingParams, p: wp.vec3, q: wp.quat, v: wp.vec3, w: wp.vec3, p_t: wp.vec3, q_t: wp.quat,
                    v_t: wp.vec3, w_t: wp.vec3) -> wp.spatial_vector:
    """Wrench ``[f, tau]`` the target exerts on the part at the state ``(p, q, v, w)`` (world axes, about A)."""
    f = (p_t - p) * c.k_lin + (v_t - v) * c.c_lin
    t = rotation_error(q_t, q) * c.k_rot + (w_t - w) * c.c_rot
    return wp.spatial_vector(f, t)


@dataclass(frozen=True)
class CouplingConfig:
    """The series compliance between a flange and the part it holds (robot structure + F/T sensor + gripper).

    Attributes:
        k_lin / k_rot: stiffness (N/m, N m/rad).
        c_lin / c_rot: damping (N s/m, N m s/rad).
        max_stretch / max_angle: a world whose part is farther than this from its target (m, rad) is
            flagged ``coupling`` and frozen: the grasp would have slipped or the controller gone unstable.
    """

    k_lin: float = 5.0e4
    k_rot: float = 2.0e3
    c_lin: float = 200.0
    c_rot: float = 2.0
    max_stretch: float = 0.01
    max_angle: float = 0.2

    def __post_init__(self):
        for name in ("k_lin", "k_rot", "max_stretch", "max_angle"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"CouplingConfig.{name} must be a finite value > 0, got {v!r}")
        for name in ("c_lin", "c_rot"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"CouplingConfig.{name} must be finite and >= 0, got {v!r}")

    def to_warp(self) -> CouplingParams:
        c = CouplingParams()
        c.enabled = 1
        c.k_lin, c.k_rot, c.c_lin, c.c_rot = self.k_lin, self.k_rot, self.c_lin, self.c_rot
        c.max_stretch, c.max_angle = self.max_stretch, self.max_angle
        return c


def no_coupling() -> CouplingParams:
    """The disabled coupling of a free part."""
    c = CouplingParams()
    c.enabled = 0
    c.k_lin = c.k_rot = c.c_lin = c.c_rot = 0.0
    c.max_stretch = c.max_angle = 1.0
    return c
