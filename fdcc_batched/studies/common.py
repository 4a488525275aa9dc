"""Pieces shared by the section 5.2 studies: mapping lists, batched J / H, singular values."""

from __future__ import annotations

import torch

from ..fused import FusedFD
from ..mappings import ForwardDynamics, Mapping, make_mapping
from ..robot import Robot
from ..virtual_model import VirtualModel

AXIS_LABELS = ["x", "y", "z", "rx", "ry", "rz"]


def build_mappings(specs: list[dict]) -> list[Mapping]:
    """Mappings from config entries like ``{"name": "fd", "gamma": 10}``."""
    out = []
    for spec in specs:
        spec = dict(spec)
        if "name" not in spec:
            raise ValueError(f"mapping entry needs a 'name', got {spec}")
        out.append(make_mapping(spec.pop("name"), **spec))
    return out


class JacobianInertiaCache:
    """``J(q)`` and the virtual ``H(q)`` per virtual model, from the fused Warp kernel (one launch per model)."""

    def __init__(self, robot: Robot, q: torch.Tensor):
        self.robot, self.q = robot, robot.check_q(q)
        self._H: dict[VirtualModel, torch.Tensor] = {}
        _, self.J, _ = FusedFD(robot, VirtualModel(1.0)).kinematics_and_inertia(q)

    def H(self, model: VirtualModel | None) -> torch.Tensor | None:
        """``(B, n, n)`` virtual inertia for ``model`` (``None`` → ``None``)."""
        if model is None:
            return None
        if model not in self._H:
            self._H[model] = FusedFD(self.robot, model).kinematics_and_inertia(self.q)[2]
        return self._H[model]

    def joint_matrix(self, mapping: Mapping) -> torch.Tensor:
        """``□(q)`` ``(B, n, 6)``."""
        return mapping.joint_matrix(self.J, self.H(mapping.virtual_model))

    def cartesian_matrix(self, mapping: Mapping) -> torch.Tensor:
        """``J □(q)`` ``(B, 6, 6)``."""
        return mapping.cartesian_matrix(self.J, self.H(mapping.virtual_model))


def extreme_singular_values(M: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(sigma_min, sigma_max)`` each ``(B,)`` of the non-trivial singular values of ``M`` ``(B, r, c)``.

    For a ``(B, n, 6)`` Cartesian → joint matrix of a redundant arm only the 6 task-space singular values count.
    """
    s = torch.linalg.svdvals(M)
    return s[..., -1], s[..., 0]


def det_manipulability(J: torch.Tensor) -> torch.Tensor:
    """Yoshikawa's manipulability ``(B,)``: ``|det J|`` for square ``J``, ``sqrt(det(J J^T))`` otherwise."""
    if J.shape[-1] == J.shape[-2]:
        return torch.linalg.det(J).abs()
    return torch.linalg.det(J @ J.transpose(-1, -2)).clamp(min=0).sqrt()


def is_fd(mapping: Mapping) -> bool:
    return isinstance(mapping, ForwardDynamics)


# keys of the scripts around a study (how they print), not of the study itself
SCRIPT_KEYS = ("verbose",)


def make_config(cls, values: dict):
    """Build the study config dataclass ``cls`` from a plain dict (a script's config: its
    :data:`SCRIPT_KEYS` are dropped), naming unknown or mistyped keys."""
    from dataclasses import fields

    values = {k: v for k, v in values.items() if k not in SCRIPT_KEYS}
    allowed = {f.name for f in fields(cls)}
    unknown = set(values) - allowed
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown keys {sorted(unknown)}; expected a subset of {sorted(allowed)}")
    return cls(**values)
