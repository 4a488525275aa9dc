"""The virtual forward-dynamics model of FDCC (thesis section 4.2.2–4.2.3).

Zero gravity, no Coriolis terms: ``q_ddot = H(q)^-1 J(q)^T f_n`` (eq. 4.3) with the joint-space inertia
``H`` of a *virtual* mass distribution: shaped by the end-effector dominance ``gamma`` (eq. 4.7, 5.1,
:class:`VirtualModel`), or the distribution of the author's ROS controller ``cartesian_controllers``
(:class:`LinkMassModel`; docs/fdcc.md, "FDCC and cartesian_controllers side by side").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .urdf import ChainSpec


@dataclass(frozen=True)
class VirtualModel:
    """Virtual mass distribution with end-effector dominance ``gamma = m_e / m_l = ip_e / ip_l`` (eq. 4.7).

    The end-effector body (the last joint's link) has mass ``m_e`` (kg) with its centre of mass at the
    end-effector frame origin, where ``f_n`` acts, and isotropic rotational inertia ``ip_e * I_3`` (kg m²)
    about it; every other link has ``m_e / gamma`` and ``ip_e / gamma * I_3`` at its joint frame origin
    (eq. 5.1: ``m_e = 1 kg``, ``ip_e = 1 kg m²``). As ``gamma → ∞`` the operational-space inertia tends to
    ``diag(m_e I_3, ip_e I_3)`` and the FD mapping to the Jacobian inverse.
    """

    gamma: float
    m_e: float = 1.0
    ip_e: float = 1.0

    def __post_init__(self) -> None:
        for name in ("gamma", "m_e", "ip_e"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"VirtualModel.{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class LinkMassModel:
    """The virtual model of ``cartesian_controllers``' ``ForwardDynamicsSolver::buildGenericModel``.

    Every moving link has ``link_mass`` (kg) at its frame origin (the joint's child frame, on the joint axis)
    with isotropic rotational inertia ``link_inertia * I_3`` (kg m²), whatever ``link_mass`` is; the end-effector
    link gets ``m_e`` and ``ip_e * I_3`` at its origin E. Where E is a fixed child of the last moving link (every
    shipped robot: ``tool0``), that link keeps its ``link_mass`` and the two are one rigid body; where E *is* the
    last moving link, ``m_e``/``ip_e`` replace its link values (the reference sets the inertia of the chain's last
    segment). Unlike :class:`VirtualModel`, the ratio ``m_e / link_mass`` need not equal ``ip_e / link_inertia``:
    with the defaults the mass ratio is 10, the inertia ratio 10⁶.
    """

    link_mass: float = 0.1
    link_inertia: float = 1e-6
    m_e: float = 1.0
    ip_e: float = 1.0

    def __post_init__(self) -> None:
        for name in ("link_mass", "link_inertia", "m_e", "ip_e"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"LinkMassModel.{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class BodyInertias:
    """Rigid-body inertias of the ``n`` moving bodies, each in its joint's child frame.

    Attributes:
        mass: ``(n,)`` kg.
        com: ``(n, 3)`` centre of mass (m) in the body frame.
        inertia: ``(n, 3, 3)`` rotational inertia about the centre of mass (kg m²), body axes.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray


def virtual_body_inertias(spec: ChainSpec, model: VirtualModel | LinkMassModel) -> BodyInertias:
    """The inertias of the chain ``spec``'s ``n`` moving bodies under ``model`` (eq. 5.1 for :class:`VirtualModel`)."""
    if isinstance(model, LinkMassModel):
        return _link_mass_body_inertias(spec, model)
    if not isinstance(model, VirtualModel):
        raise TypeError(f"model must be a VirtualModel or LinkMassModel, got {type(model).__name__}")
    n = spec.dof
    mass = np.full(n, model.m_e / model.gamma)
    mass[-1] = model.m_e
    com = np.zeros((n, 3))
    com[-1] = spec.T_n_E[:3, 3]
    ip = np.full(n, model.ip_e / model.gamma)
    ip[-1] = model.ip_e
    inertia = ip[:, None, None] * np.eye(3)[None]
    return BodyInertias(mass=mass, com=com, inertia=inertia)


def _link_mass_body_inertias(spec: ChainSpec, model: LinkMassModel) -> BodyInertias:
    n = spec.dof
    mass = np.full(n, model.link_mass)
    com = np.zeros((n, 3))
    inertia = np.full(n, model.link_inertia)[:, None, None] * np.eye(3)[None]
    if spec.ee_link == spec.link_names[-1]:
        mass[-1], inertia[-1] = model.m_e, model.ip_e * np.eye(3)
        return BodyInertias(mass=mass, com=com, inertia=inertia)
    # link mass at the last link's origin and the end-effector mass at E make one rigid body: combined centre of
    # mass, and both inertias moved there by the parallel-axis theorem (isotropic, so E's axes do not matter)
    p_E = np.asarray(spec.T_n_E[:3, 3], float)
    m = model.link_mass + model.m_e
    c = model.m_e * p_E / m

    def parallel_axis(mass_: float, r: np.ndarray) -> np.ndarray:
        return mass_ * (float(r @ r) * np.eye(3) - np.outer(r, r))

    mass[-1], com[-1] = m, c
    inertia[-1] = ((model.link_inertia + model.ip_e) * np.eye(3) + parallel_axis(model.link_mass, -c)
                   + parallel_axis(model.m_e, p_E - c))
    return BodyInertias(mass=mass, com=com, inertia=inertia)


def _skew_sq(c: torch.Tensor) -> torch.Tensor:
    """``[c]x [c]x^T = |c|² I - c c^T`` for ``c`` of shape ``(..., 3)`` → ``(..., 3, 3)``."""
    eye = torch.eye(3, dtype=c.dtype, device=c.device)
    return (c * c).sum(-1)[..., None, None] * eye - c[..., :, None] * c[..., None, :]


def crba(R: torch.Tensor, p: torch.Tensor, z: torch.Tensor, bodies: BodyInertias) -> torch.Tensor:
    """Joint-space inertia ``H(q)`` of a serial chain by the composite-rigid-body algorithm, batched.

    Works in base-frame spatial coordinates about the base origin: the composite inertia of bodies
    ``j..n-1`` (mass ``M_j``, first moment ``h_j``, rotational inertia about the origin ``Ibar_j``) applied to
    joint ``j``'s motion axis ``S_j = (z_j, p_j × z_j)`` gives the force ``F_j``; then
    ``H_ij = S_i · F_j`` for ``i <= j`` (Featherstone, Rigid Body Dynamics Algorithms, ch. 6).

    Args:
        R: ``(B, n, 3, 3)`` rotations of the joint child frames in the base frame.
        p: ``(B, n, 3)`` their origins (m).
        z: ``(B, n, 3)`` joint axes in the base frame.
        bodies: inertias of the ``n`` bodies in their joint frames.

    Returns:
        ``(B, n, n)`` symmetric positive definite ``H`` (kg m², kg m, kg as the axes imply).
    """
    kw = dict(dtype=R.dtype, device=R.device)
    m = torch.as_tensor(bodies.mass, **kw)
    com = torch.as_tensor(bodies.com, **kw)
    Ic = torch.as_tensor(bodies.inertia, **kw)
    c = p + torch.einsum("bnij,nj->bni", R, com)
    I_world = R @ Ic @ R.transpose(-1, -2)
    Ibar = I_world + m[:, None, None] * _skew_sq(c)
    h = m[:, None] * c

    def suffix_sum(x: torch.Tensor) -> torch.Tensor:
        return x.flip(1).cumsum(1).flip(1)

    M_c, h_c, Ibar_c = suffix_sum(m.expand(R.shape[0], -1)), suffix_sum(h), suffix_sum(Ibar)
    v = torch.linalg.cross(p, z, dim=-1)
    L = torch.einsum("bnij,bnj->bni", Ibar_c, z) + torch.linalg.cross(h_c, v, dim=-1)
    P = M_c[..., None] * v + torch.linalg.cross(z, h_c, dim=-1)
    G = torch.einsum("bik,bjk->bij", z, L) + torch.einsum("bik,bjk->bij", v, P)
    upper = torch.triu(torch.ones(G.shape[-1], G.shape[-1], dtype=torch.bool, device=G.device))
    return torch.where(upper, G, G.transpose(-1, -2))
