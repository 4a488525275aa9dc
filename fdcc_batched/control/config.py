"""Configuration of the FDCC controller (Algorithm 1) and its specialisations of thesis section 4.3.3."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

INTEGRATIONS = ("instantaneous", "accumulating")  # Table 4.2, Table 4.3
NET_FORCES = ("full", "motion", "force")  # eq. 4.1, eq. 4.9, eq. 4.10
FEEDBACKS = ("measured", "virtual")
MAPPINGS = ("fd", "jt", "ji", "dls", "sdls")


def _vec6(name: str, value) -> tuple[float, ...]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (6,)) if np.ndim(value) == 0 else np.asarray(value, float)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be a non-negative finite scalar or 6 values [lin x3, rot x3], got {value!r}")
    return tuple(float(v) for v in arr)


def _frame(name: str, value) -> tuple | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if arr.shape != (4, 4) or not np.all(np.isfinite(arr)) or not np.allclose(arr[3], [0, 0, 0, 1]):
        raise ValueError(f"{name} must be a finite 4x4 homogeneous transform or None, got {value!r}")
    R = arr[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
        raise ValueError(f"{name}'s rotation block is not orthonormal: {R.tolist()}")
    return tuple(map(tuple, arr.tolist()))


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of :class:`~fdcc_batched.control.controller.FDCC`.

    Attributes:
        mapping: ``fd`` (FDCC, ``q_ddot = H^-1 J^T f_c``, eq. 4.3) or, for comparison, an admittance
            controller mapping the same Cartesian reference through ``ji``, ``dls``, ``sdls`` or ``jt``.
        gamma: end-effector dominance of the virtual model (eq. 4.7); ``fd`` only.
        dls_alpha / sdls_gamma_max: damping of ``dls`` / clamp of ``sdls``.
        K / D: virtual stiffness (N/m, N m/rad) and damping (N s/m, N m s/rad) of eq. 4.1, 6 values.
        K_P / K_D: PD gains on the net force, ``f_c = K_P f_n + K_D f_n_dot`` (eq. 4.8), 6 values.
        dt: fixed virtual time step (s) of the integration, independent of the control rate.
        iterations: internal iterations per control cycle; many turn motion tracking into an IK solver.
        integration: ``instantaneous`` (Table 4.2, ``q_dot_last = 0``) or ``accumulating`` (Table 4.3).
        net_force: ``full`` (eq. 4.1), ``motion`` (``f_n = K dx``, eq. 4.9) or ``force`` (``f_n = f_d - f``, 4.10).
        feedback: start each cycle from the ``measured`` joint state (Algorithm 1) or from the controller's
            own ``virtual`` state (open-loop command generation, Fig. 4.6).
        nullspace_damping: ``c`` (1/s) of ``-c (I - J^+ J) q_dot`` added to ``q_ddot`` for redundant arms.
        joint_limit_margin: keep commands this far (rad) inside the URDF position limits.
        max_force / max_torque: sensor or target wrench beyond these (N, N m) rejects the robot's input.
        q_tolerance: measured ``q`` beyond the limits by more than this (rad) rejects the robot's input.
        T_E_C / T_E_S: controlled frame C and sensor frame S in the end-effector frame E (4x4), None = E.
    """

    mapping: str = "fd"
    gamma: float = 100.0
    dls_alpha: float = 0.1
    sdls_gamma_max: float = math.pi / 4
    K: tuple = (0.0,) * 6
    D: tuple = (0.0,) * 6
    K_P: tuple = (1.0,) * 6
    K_D: tuple = (0.0,) * 6
    dt: float = 0.01
    iterations: int = 1
    integration: str = "instantaneous"
    net_force: str = "full"
    feedback: str = "virtual"
    nullspace_damping: float = 0.0
    joint_limit_margin: float = 0.0
    max_force: float = 1000.0
    max_torque: float = 200.0
    q_tolerance: float = 0.05
    T_E_C: tuple | None = None
    T_E_S: tuple | None = field(default=None)

    def __post_init__(self) -> None:
        def check(cond: bool, msg: str) -> None:
            if not cond:
                raise ValueError(f"ControllerConfig: {msg}")

        check(self.mapping in MAPPINGS, f"mapping must be one of {MAPPINGS}, got {self.mapping!r}")
        check(self.integration in INTEGRATIONS, f"integration must be one of {INTEGRATIONS}, got {self.integration!r}")
        check(self.net_force in NET_FORCES, f"net_force must be one of {NET_FORCES}, got {self.net_force!r}")
        check(self.feedback in FEEDBACKS, f"feedback must be one of {FEEDBACKS}, got {self.feedback!r}")
        for name in ("gamma", "dt", "max_force", "max_torque", "sdls_gamma_max"):
            v = getattr(self, name)
            check(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, f"{name} must be > 0, got {v!r}")
        for name in ("dls_alpha", "nullspace_damping", "joint_limit_margin", "q_tolerance"):
            v = getattr(self, name)
            check(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0, f"{name} must be >= 0, got {v!r}")
        check(isinstance(self.iterations, int) and self.iterations >= 1, f"iterations must be an int >= 1, got {self.iterations!r}")
        for name in ("K", "D", "K_P", "K_D"):
            object.__setattr__(self, name, _vec6(name, getattr(self, name)))
        object.__setattr__(self, "T_E_C", _frame("T_E_C", self.T_E_C))
        object.__setattr__(self, "T_E_S", _frame("T_E_S", self.T_E_S))

    def with_(self, **changes) -> "ControllerConfig":
        """A copy with ``changes`` applied (validated again)."""
        return replace(self, **changes)


def motion_tracking(K: float | tuple = 1.0, iterations: int = 10, dt: float = 0.1, mapping: str = "fd",
                    **kw) -> ControllerConfig:
    """Sampled motion tracking, ``f_n = K (x^d - x)`` (eq. 4.9, Fig. 4.6): instantaneous integration on the
    controller's own state; many ``iterations`` make it an IK solver."""
    return ControllerConfig(mapping=mapping, K=K, dt=dt, iterations=iterations, integration="instantaneous",
                            net_force="motion", feedback="virtual", **kw)


def free_force_control(K_P: float | tuple = 1.0, dt: float = 0.01, integration: str = "instantaneous",
                       **kw) -> ControllerConfig:
    """Free force control, ``f_n = f^d - f`` (eq. 4.10): no restoring spring; ``D`` may still be given."""
    return ControllerConfig(K_P=K_P, dt=dt, integration=integration, net_force="force", **kw)


def compliance_control(K: float | tuple, D: float | tuple, K_P: float | tuple = 1.0, dt: float = 0.01,
                       integration: str = "accumulating", **kw) -> ControllerConfig:
    """Compliance control with the full net force of eq. 4.1 (spring-damper end effector)."""
    return ControllerConfig(K=K, D=D, K_P=K_P, dt=dt, integration=integration, net_force="full", **kw)
