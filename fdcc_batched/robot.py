"""Robots: a validated serial chain with batched float64 kinematics and the FDCC virtual dynamics."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import torch
import pytorch_kinematics as pk

from .pk_chain import build_serial_chain
from .urdf import ChainSpec, parse_urdf_file
from .spd import solve_spd
from .virtual_model import VirtualModel, crba, virtual_body_inertias

ROBOT_DIR = Path(__file__).parent / "robots"
# name → (URDF file in fdcc_batched/robots, default end-effector link)
SHIPPED_ROBOTS: dict[str, tuple[str, str]] = {
    "ur10": ("ur10.urdf", "tool0"),
    "ur10e": ("ur10e.urdf", "tool0"),
    "lwa4p": ("lwa4p.urdf", "tool0"),
    "kr16_2": ("kr16_2.urdf", "tool0"),
    "panda": ("panda.urdf", "tool0"),
}


def _check_finite(x: torch.Tensor, name: str) -> None:
    # One reduction first: torch.isfinite(x).all() costs ~50 ns/element on this CPU build, which would
    # dominate the fused FD step; a sum is NaN/inf iff an element is (or on overflow, hence the recheck).
    if not bool(torch.isfinite(x.sum())) and not bool(torch.isfinite(x).all()):
        raise ValueError(f"{name} contains NaN or inf")


@dataclass(frozen=True)
class Kinematics:
    """Batched kinematic state at configurations ``q`` ``(B, n)``.

    Attributes:
        T_B_E: ``(B, 4, 4)`` end-effector pose in the base frame.
        J: ``(B, 6, n)`` geometric Jacobian in the base frame at the end-effector origin, linear rows first.
        R: ``(B, n, 3, 3)`` joint child-frame rotations in the base frame.
        p: ``(B, n, 3)`` joint child-frame origins (m).
        z: ``(B, n, 3)`` joint axes in the base frame.
    """

    T_B_E: torch.Tensor
    J: torch.Tensor
    R: torch.Tensor
    p: torch.Tensor
    z: torch.Tensor


class Robot:
    """A serial robot for FDCC: kinematics through pytorch-kinematics, virtual dynamics, IK mappings.

    Every method takes joint positions ``q`` of shape ``(B, n)`` in the robot's dtype and device.
    """

    def __init__(self, spec: ChainSpec, dtype: torch.dtype = torch.float64, device: str | torch.device = "cpu"):
        if dtype not in (torch.float32, torch.float64):
            raise ValueError(f"dtype must be torch.float32 or torch.float64, got {dtype}")
        self.spec = spec
        self.dtype = dtype
        self.device = torch.device(device)
        self.chain: pk.SerialChain = build_serial_chain(spec, dtype, self.device)
        self._dof_frames = self.chain._serial_dof_frame_indices
        self._ee_frame = self.chain._serial_eef_frame_idx
        self._axes = torch.as_tensor(spec.axes, dtype=dtype, device=self.device)
        self.lower = torch.as_tensor(spec.lower, dtype=dtype, device=self.device)
        self.upper = torch.as_tensor(spec.upper, dtype=dtype, device=self.device)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def dof(self) -> int:
        return self.spec.dof

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, ee={self.spec.ee_link!r}, {self.dtype}, {self.device})"

    def check_q(self, q: torch.Tensor, name: str = "q") -> torch.Tensor:
        """Validate joint positions: a finite ``(B, n)`` tensor in the robot's dtype and device."""
        if not isinstance(q, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor of shape (B, {self.dof}), got {type(q).__name__}")
        if q.ndim != 2 or q.shape[1] != self.dof or q.shape[0] < 1:
            raise ValueError(f"{name} must have shape (B, {self.dof}) for {self.name}, got {tuple(q.shape)}")
        if q.dtype != self.dtype:
            raise TypeError(f"{name} must have dtype {self.dtype} (the robot's), got {q.dtype}")
        if q.device != self.device:
            raise ValueError(f"{name} is on {q.device}, the robot on {self.device}")
        _check_finite(q, name)
        return q

    def check_wrench(self, f: torch.Tensor, batch: int, name: str = "f") -> torch.Tensor:
        """Validate a wrench ``[f, tau]`` of shape ``(B, 6)`` (N, N m) matching ``batch``."""
        if not isinstance(f, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor of shape ({batch}, 6), got {type(f).__name__}")
        if f.shape != (batch, 6):
            raise ValueError(f"{name} must have shape ({batch}, 6), got {tuple(f.shape)}")
        if f.dtype != self.dtype or f.device != self.device:
            raise TypeError(f"{name} must be {self.dtype} on {self.device}, got {f.dtype} on {f.device}")
        _check_finite(f, name)
        return f

    def kinematics(self, q: torch.Tensor) -> Kinematics:
        """FK of every joint frame plus the end-effector pose and Jacobian, from one FK pass."""
        self.check_q(q)
        frames = self.chain.forward_kinematics_tensor(q)  # (num_frames, B, 4, 4)
        T_B_E = frames[self._ee_frame]
        T_dof = frames[self._dof_frames].transpose(0, 1)  # (B, n, 4, 4)
        R, p = T_dof[..., :3, :3], T_dof[..., :3, 3]
        J = self.chain.jacobian_tensor(q, all_transforms=frames)
        z = torch.einsum("bnij,nj->bni", R, self._axes)
        return Kinematics(T_B_E=T_B_E, J=J, R=R, p=p, z=z)

    def fk(self, q: torch.Tensor) -> torch.Tensor:
        """End-effector pose ``T_B_E`` ``(B, 4, 4)`` at ``q`` ``(B, n)``."""
        self.check_q(q)
        return self.chain.forward_kinematics_tensor(q)[self._ee_frame]

    def jacobian(self, q: torch.Tensor) -> torch.Tensor:
        """Geometric Jacobian ``J`` ``(B, 6, n)``: base frame, at the end-effector origin, linear rows first."""
        self.check_q(q)
        return self.chain.jacobian_tensor(q)

    def virtual_inertia(self, q: torch.Tensor, gamma: float, m_e: float = 1.0, ip_e: float = 1.0,
                        kin: Kinematics | None = None) -> torch.Tensor:
        """Joint-space inertia ``H(q)`` ``(B, n, n)`` of the virtual model with dominance ``gamma`` (eq. 4.7, 5.1).

        ``kin`` reuses a :meth:`kinematics` result at the same ``q``.
        """
        bodies = virtual_body_inertias(self.spec, VirtualModel(gamma, m_e, ip_e))
        kin = self.kinematics(q) if kin is None else kin
        return crba(kin.R, kin.p, kin.z, bodies)

    def forward_dynamics(self, q: torch.Tensor, f: torch.Tensor, gamma: float, m_e: float = 1.0,
                         ip_e: float = 1.0) -> torch.Tensor:
        """Virtual joint accelerations ``q_ddot = H^-1 J^T f_n`` (eq. 4.3), ``(B, n)`` rad/s², for ``f`` ``(B, 6)``."""
        kin = self.kinematics(q)
        self.check_wrench(f, q.shape[0])
        H = self.virtual_inertia(q, gamma, m_e, ip_e, kin=kin)
        return solve_spd(H, torch.einsum("bji,bj->bi", kin.J, f))

    def mapping(self, name: str, **params):
        """A Cartesian → joint / Cartesian → Cartesian mapping bound to this robot; see :mod:`fdcc_batched.mappings`."""
        from .mappings import BoundMapping, make_mapping

        return BoundMapping(self, make_mapping(name, **params))

    def sample_configurations(self, batch: int, generator: torch.Generator, low: float = -math.pi,
                              high: float = math.pi) -> torch.Tensor:
        """``(batch, n)`` joint positions uniform in ``[low, high]`` (rad), drawn from ``generator``."""
        u = torch.rand(batch, self.dof, generator=generator, dtype=self.dtype, device=generator.device)
        return (low + (high - low) * u).to(self.device)

    def sample_in_range(self, batch: int, generator: torch.Generator) -> torch.Tensor:
        """``(batch, n)`` joint positions uniform within each joint's sampling range (rad): its limits, or
        the ``continuous_range`` of a continuous joint (see :class:`~fdcc_batched.urdf.ChainSpec`)."""
        lo = torch.as_tensor(self.spec.sample_lower, dtype=self.dtype, device=generator.device)
        hi = torch.as_tensor(self.spec.sample_upper, dtype=self.dtype, device=generator.device)
        u = torch.rand(batch, self.dof, generator=generator, dtype=self.dtype, device=generator.device)
        return (lo + (hi - lo) * u).to(self.device)

    def to(self, device: str | torch.device) -> "Robot":
        """The same robot on another device."""
        return Robot(self.spec, self.dtype, device)


def load_robot(name_or_path: str | Path, ee_link: str | None = None, dtype: torch.dtype = torch.float64,
               device: str | torch.device = "cpu", hold: dict[str, float] | None = None,
               continuous_range: tuple[float, float] = (-math.pi, math.pi)) -> Robot:
    """Load a shipped robot by name (``"ur10"``, ``"lwa4p"``, ``"kr16_2"``, ``"panda"``) or a URDF by path.

    A URDF as the arm ships it works: a gripper's finger joints (or any movable joint off the base-to-
    end-effector path) are held at ``hold.get(name, 0)`` and listed in ``robot.spec.held``; ``continuous``
    joints are unlimited revolute joints; meshes are never loaded.

    Args:
        name_or_path: a key of :data:`SHIPPED_ROBOTS` or a path to a ``.urdf`` file.
        ee_link: end-effector link; default ``tool0`` for shipped robots, the single leaf link otherwise.
        dtype: float64 (default; needed for the ≤1e-12 agreement) or float32.
        device: torch device.
        hold: joint name -> constant value (rad or m); see :func:`~fdcc_batched.urdf.parse_urdf`.
        continuous_range: ``(low, high)`` rad, sampling range of continuous joints (:meth:`Robot.sample_in_range`).

    Raises:
        ValueError: unknown robot name; :class:`~fdcc_batched.urdf.URDFError` for an unsupported URDF.
        FileNotFoundError: a path that does not exist.
    """
    key = str(name_or_path)
    if key in SHIPPED_ROBOTS:
        fname, default_ee = SHIPPED_ROBOTS[key]
        spec = parse_urdf_file(ROBOT_DIR / fname, ee_link or default_ee, hold=hold, continuous_range=continuous_range)
    elif key.endswith(".urdf") or Path(key).exists():
        spec = parse_urdf_file(key, ee_link, hold=hold, continuous_range=continuous_range)
    else:
        raise ValueError(f"unknown robot {key!r}: expected one of {sorted(SHIPPED_ROBOTS)} or a path to a .urdf file")
    return Robot(spec, dtype=dtype, device=device)
