"""Cartesian → joint and Cartesian → Cartesian mappings of thesis Fig. 5.8, batched, one interface.

A mapping ``□`` turns a Cartesian control wrench ``f`` ``(B, 6)`` into joint accelerations ``q_ddot = □ f``
(Fig. 5.8 a) and, through ``J``, into end-effector accelerations ``x_ddot = J □ f`` (Fig. 5.8 b):

============  ================================  ===========================================
name          ``□``                             notes
============  ================================  ===========================================
``ji``        ``J^-1`` (``J^+`` if ``n != 6``)    Jacobian inverse / Moore-Penrose pseudoinverse (eq. 2.9)
``jt``        ``J^T``                           Jacobian transpose
``dls``       ``(J^T J + alpha² I)^-1 J^T``     damped least squares (eq. 2.11)
``sdls``      (non-linear)                      selectively damped least squares (Buss & Kim 2005)
``fd``        ``H^-1 J^T``                      forward dynamics with dominance ``gamma`` (eq. 4.3)
============  ================================  ===========================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import torch

from .spd import solve_spd
from .virtual_model import VirtualModel


class Mapping:
    """Base class: subclasses define :meth:`joint_matrix` (linear ones) or override :meth:`joint_acceleration`.

    ``J`` is ``(B, 6, n)``; ``H`` ``(B, n, n)`` the virtual inertia (only ``fd`` uses it); ``f`` ``(B, 6)``.
    """

    name: str = ""
    linear: bool = True

    @property
    def virtual_model(self) -> VirtualModel | None:
        """The virtual model whose ``H`` the mapping needs, or ``None``."""
        return None

    def joint_matrix(self, J: torch.Tensor, H: torch.Tensor | None = None) -> torch.Tensor:
        """The Cartesian → joint matrix ``□`` ``(B, n, 6)`` (Fig. 5.8 a)."""
        raise NotImplementedError

    def cartesian_matrix(self, J: torch.Tensor, H: torch.Tensor | None = None) -> torch.Tensor:
        """The Cartesian → Cartesian matrix ``J □`` ``(B, 6, 6)`` (Fig. 5.8 b)."""
        return J @ self.joint_matrix(J, H)

    def joint_acceleration(self, J: torch.Tensor, f: torch.Tensor, H: torch.Tensor | None = None) -> torch.Tensor:
        """``q_ddot = □ f`` ``(B, n)`` for ``f`` ``(B, 6)``."""
        return (self.joint_matrix(J, H) @ f[..., None])[..., 0]

    def cartesian_acceleration(self, J: torch.Tensor, f: torch.Tensor, H: torch.Tensor | None = None) -> torch.Tensor:
        """``x_ddot = J □ f`` ``(B, 6)``."""
        return (J @ self.joint_acceleration(J, f, H)[..., None])[..., 0]


@dataclass(frozen=True)
class JacobianInverse(Mapping):
    """``J^-1`` for square ``J``, the Moore-Penrose pseudoinverse ``J^+ = V Sigma^+ U^T`` otherwise (eq. 2.9)."""

    name = "ji"

    def joint_matrix(self, J, H=None):
        if J.shape[-1] == J.shape[-2]:
            return torch.linalg.inv(J)
        return torch.linalg.pinv(J)

    def joint_acceleration(self, J, f, H=None):
        if J.shape[-1] == J.shape[-2]:
            return torch.linalg.solve(J, f)
        return super().joint_acceleration(J, f, H)


@dataclass(frozen=True)
class JacobianTranspose(Mapping):
    """``J^T``."""

    name = "jt"

    def joint_matrix(self, J, H=None):
        return J.transpose(-1, -2)


@dataclass(frozen=True)
class DampedLeastSquares(Mapping):
    """``(J^T J + alpha² I)^-1 J^T`` (eq. 2.11); ``alpha = 0`` is the pseudoinverse.

    Computed as ``J^T (J J^T + alpha² I)^-1`` when ``n > 6`` (the same matrix, a smaller solve).
    """

    alpha: float = 0.1
    name = "dls"

    def __post_init__(self):
        if not (math.isfinite(self.alpha) and self.alpha >= 0):
            raise ValueError(f"DLS alpha must be a finite number >= 0, got {self.alpha!r}")

    def joint_matrix(self, J, H=None):
        Jt = J.transpose(-1, -2)
        n = J.shape[-1]
        if n > J.shape[-2]:
            eye = torch.eye(J.shape[-2], dtype=J.dtype, device=J.device)
            return torch.linalg.solve(J @ Jt + self.alpha**2 * eye, J).transpose(-1, -2)
        eye = torch.eye(n, dtype=J.dtype, device=J.device)
        return torch.linalg.solve(Jt @ J + self.alpha**2 * eye, Jt)

    def joint_acceleration(self, J, f, H=None):
        Jt = J.transpose(-1, -2)
        if J.shape[-1] > J.shape[-2]:
            return super().joint_acceleration(J, f, H)
        eye = torch.eye(J.shape[-1], dtype=J.dtype, device=J.device)
        return torch.linalg.solve(Jt @ J + self.alpha**2 * eye, (Jt @ f[..., None])[..., 0])


def _clamp_max_abs(w: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
    """Buss & Kim's ClampMaxAbs: scale ``w`` ``(..., n)`` so that ``max |w_j| <= d`` ``(...)``."""
    m = w.abs().amax(-1)
    scale = torch.where(m > d, d / torch.where(m > 0, m, torch.ones_like(m)), torch.ones_like(m))
    return w * scale[..., None]


@dataclass(frozen=True)
class SelectivelyDampedLeastSquares(Mapping):
    """Selectively damped least squares (Buss & Kim 2005), batched; non-linear in ``f``.

    With ``J = U Sigma V^T`` and ``alpha_i = u_i^T f``, each singular direction contributes
    ``phi_i = ClampMaxAbs(alpha_i / sigma_i v_i, gamma_i)`` with ``gamma_i = min(1, N_i / M_i) gamma_max``,
    ``N_i = sum_l ||u_{l,i}||`` and ``M_i = sigma_i^-1 sum_j |v_{j,i}| sum_l ||J_{l,j}||``; the sum is clamped
    to ``gamma_max`` (rad). The linear and the angular rows of the 6-D task count as Buss & Kim's two
    end-effector blocks ``l``. Singular values below ``rcond * sigma_max`` contribute nothing.
    """

    gamma_max: float = math.pi / 4
    rcond: float = 1e-12
    name = "sdls"
    linear = False

    def __post_init__(self):
        if not (math.isfinite(self.gamma_max) and self.gamma_max > 0):
            raise ValueError(f"SDLS gamma_max must be a positive finite number, got {self.gamma_max!r}")

    def joint_matrix(self, J, H=None):
        raise ValueError("SDLS is non-linear in f and has no mapping matrix; use joint_acceleration(J, f)")

    def joint_acceleration(self, J, f, H=None):
        U, S, Vh = torch.linalg.svd(J, full_matrices=False)  # (B,6,r), (B,r), (B,r,n)
        keep = S > self.rcond * S[..., :1]
        S_safe = torch.where(keep, S, torch.ones_like(S))
        alpha = torch.einsum("bki,bk->bi", U, f)
        N = U[:, :3, :].norm(dim=1) + U[:, 3:, :].norm(dim=1)  # (B, r)
        col_norms = J[:, :3, :].norm(dim=1) + J[:, 3:, :].norm(dim=1)  # (B, n)
        M = torch.einsum("bij,bj->bi", Vh.abs(), col_norms) / S_safe
        gamma_i = torch.clamp(N / M, max=1.0) * self.gamma_max
        phi_i = (alpha / S_safe)[..., None] * Vh  # (B, r, n)
        phi_i = _clamp_max_abs(phi_i, gamma_i) * keep[..., None]
        gmax = torch.full(f.shape[:-1], self.gamma_max, dtype=f.dtype, device=f.device)
        return _clamp_max_abs(phi_i.sum(1), gmax)


@dataclass(frozen=True)
class ForwardDynamics(Mapping):
    """``H^-1 J^T`` with ``H`` the virtual inertia of end-effector dominance ``gamma`` (eq. 4.3, 4.7, 5.1)."""

    gamma: float = 1.0
    m_e: float = 1.0
    ip_e: float = 1.0
    name = "fd"

    def __post_init__(self):
        VirtualModel(self.gamma, self.m_e, self.ip_e)

    @property
    def virtual_model(self) -> VirtualModel:
        return VirtualModel(self.gamma, self.m_e, self.ip_e)

    @staticmethod
    def _need(H):
        if H is None:
            raise ValueError("the fd mapping needs the virtual inertia H (B, n, n)")
        return H

    def joint_matrix(self, J, H=None):
        return solve_spd(self._need(H), J.transpose(-1, -2))

    def joint_acceleration(self, J, f, H=None):
        return solve_spd(self._need(H), (J.transpose(-1, -2) @ f[..., None])[..., 0])


MAPPINGS: dict[str, type[Mapping]] = {
    "ji": JacobianInverse,
    "jt": JacobianTranspose,
    "dls": DampedLeastSquares,
    "sdls": SelectivelyDampedLeastSquares,
    "fd": ForwardDynamics,
}


def make_mapping(name: str, **params) -> Mapping:
    """Build a mapping by name (``ji``, ``jt``, ``dls``, ``sdls``, ``fd``) with its parameters.

    Examples: ``make_mapping("dls", alpha=0.05)``, ``make_mapping("fd", gamma=100)``.
    """
    key = name.lower()
    if key not in MAPPINGS:
        raise ValueError(f"unknown mapping {name!r}: expected one of {sorted(MAPPINGS)}")
    cls = MAPPINGS[key]
    allowed = {f.name for f in fields(cls)}
    unknown = set(params) - allowed
    if unknown:
        raise TypeError(f"mapping {key!r} takes parameters {sorted(allowed)}, got unknown {sorted(unknown)}")
    return cls(**params)


def mapping_label(mapping: Mapping) -> str:
    """Short plot label, e.g. ``"FD γ=100"``, ``"DLS α=0.1"``."""
    if isinstance(mapping, ForwardDynamics):
        return f"FD γ={mapping.gamma:g}"
    if isinstance(mapping, DampedLeastSquares):
        return f"DLS α={mapping.alpha:g}"
    return mapping.name.upper()


class BoundMapping:
    """A :class:`Mapping` bound to a :class:`~fdcc_batched.robot.Robot`: the same methods, taking ``q`` ``(B, n)``."""

    def __init__(self, robot, mapping: Mapping):
        self.robot = robot
        self.mapping = mapping

    def __repr__(self) -> str:
        return f"BoundMapping({self.robot.name!r}, {self.mapping!r})"

    def _JH(self, q: torch.Tensor):
        kin = self.robot.kinematics(q)
        vm = self.mapping.virtual_model
        H = None if vm is None else self.robot.virtual_inertia(q, vm.gamma, vm.m_e, vm.ip_e, kin=kin)
        return kin.J, H

    def joint_matrix(self, q: torch.Tensor) -> torch.Tensor:
        """``□(q)`` ``(B, n, 6)``."""
        return self.mapping.joint_matrix(*self._JH(q))

    def cartesian_matrix(self, q: torch.Tensor) -> torch.Tensor:
        """``J □(q)`` ``(B, 6, 6)``."""
        return self.mapping.cartesian_matrix(*self._JH(q))

    def joint_acceleration(self, q: torch.Tensor, f: torch.Tensor) -> torch.Tensor:
        """``q_ddot = □ f`` ``(B, n)`` rad/s² for the wrench ``f`` ``(B, 6)``."""
        J, H = self._JH(q)
        self.robot.check_wrench(f, q.shape[0])
        return self.mapping.joint_acceleration(J, f, H)

    def cartesian_acceleration(self, q: torch.Tensor, f: torch.Tensor) -> torch.Tensor:
        """``x_ddot = J □ f`` ``(B, 6)`` ([m/s², rad/s²]) for ``f`` ``(B, 6)``."""
        J, H = self._JH(q)
        self.robot.check_wrench(f, q.shape[0])
        return self.mapping.cartesian_acceleration(J, f, H)
