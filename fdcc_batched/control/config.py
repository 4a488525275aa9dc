"""Configuration of the FDCC controller (Algorithm 1), its specialisations of thesis section 4.3.3, and the choices of
the author's ROS controller ``cartesian_controllers`` as presets of the same controller (docs/fdcc.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..virtual_model import LinkMassModel, VirtualModel

INTEGRATIONS = ("instantaneous", "accumulating", "explicit")  # Table 4.2, Table 4.3, cartesian_controllers
NET_FORCES = ("full", "motion", "force")  # eq. 4.1, eq. 4.9, eq. 4.10
FEEDBACKS = ("measured", "virtual", "synchronized")
MAPPINGS = ("fd", "jt", "ji", "dls", "sdls")
VIRTUAL_MODELS = ("dominance", "link_mass")  # eq. 4.7 / 5.1, cartesian_controllers
STIFFNESS_FRAMES = ("base", "controlled")
LIMIT_VELOCITIES = ("drop", "keep")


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
        virtual_model: the mass distribution behind ``H``: ``dominance`` (eq. 4.7 / 5.1: ``m_e = 1 kg``,
            ``ip_e = 1 kg m²``, every other link ``1/gamma`` of both) or ``link_mass`` (cartesian_controllers: every
            moving link ``link_mass`` and ``link_inertia``, the end effector 1 kg and 1 kg m²;
            :class:`~fdcc_batched.virtual_model.LinkMassModel`).
        gamma: end-effector dominance ``gamma`` of the ``dominance`` model (eq. 4.7); ``fd`` only.
        link_mass / link_inertia: virtual link mass (kg) and isotropic rotational link inertia (kg m²) of the
            ``link_mass`` model (cartesian_controllers: 0.1, and 1e-6 fixed).
        dls_alpha / sdls_gamma_max: damping of ``dls`` / clamp of ``sdls``.
        K / D: virtual stiffness (N/m, N m/rad) and damping (N s/m, N m s/rad) of eq. 4.1, 6 values.
        K_P / K_D: PD gains on the net force, ``f_c = K_P f_n + K_D f_n_dot`` (eq. 4.8), 6 values.
        dt: fixed virtual time step (s) of the integration, independent of the control rate.
        iterations: internal iterations per control cycle; many turn motion tracking into an IK solver.
        integration: ``instantaneous`` (Table 4.2, ``q_dot_last = 0``), ``accumulating`` (Table 4.3, semi-implicit:
            ``q_dot += q_ddot dt; q += q_dot dt``) or ``explicit`` (cartesian_controllers' forward Euler: ``q`` moves by
            the *previous* ``q_dot dt``, then ``q_dot += q_ddot dt``).
        velocity_decay: factor ``c`` in ``(0, 1]`` on the velocity each step produces (``accumulating`` / ``explicit``;
            cartesian_controllers: 0.9, "10 % global damping against unwanted null space motion").
        net_force: ``full`` (eq. 4.1), ``motion`` (``f_n = K dx``, eq. 4.9) or ``force`` (``f_n = f_d - f``, 4.10).
        feedback: start each cycle from the ``measured`` joint state (Algorithm 1), from the controller's own
            ``virtual`` state (open-loop command generation, Fig. 4.6), or ``synchronized`` as cartesian_controllers
            does: the measured ``q`` but the controller's own ``q_dot``, and the first iteration's pose error taken at
            the controller's last commanded ``q`` (its end-effector pose is only refreshed after a simulated step).
        max_position_error / max_rotation_error: the pose error ``dx`` is scaled down to at most this norm of its
            position part (m) / rotation vector (rad) before ``K`` (cartesian_controllers: 1 m, 1 rad); inf = none.
        stiffness_frame: ``K`` and ``D`` are diagonal in the ``base`` axes, or in the ``controlled`` frame C's axes
            (``R_B_C diag R_B_C^T`` per 3x3 block, at the iteration's configuration; cartesian_controllers'
            ``compliance_ref_link``). ``K_P`` / ``K_D`` are in base axes either way.
        nullspace_damping: ``c`` (1/s) of ``-c (I - J^+ J) q_dot`` added to ``q_ddot`` for redundant arms.
        joint_limit_margin: keep commands this far (rad) inside the URDF position limits.
        joint_limit_velocity: at a limit, ``drop`` the velocity into it, or ``keep`` it (cartesian_controllers only
            clamps the position).
        max_force / max_torque: sensor or target wrench beyond these (N, N m) rejects the robot's input.
        q_tolerance: measured ``q`` beyond the limits by more than this (rad) rejects the robot's input.
        T_E_C / T_E_S: controlled frame C and sensor frame S in the end-effector frame E (4x4), None = E.
    """

    mapping: str = "fd"
    virtual_model: str = "dominance"
    gamma: float = 100.0
    link_mass: float = 0.1
    link_inertia: float = 1e-6
    dls_alpha: float = 0.1
    sdls_gamma_max: float = math.pi / 4
    K: tuple = (0.0,) * 6
    D: tuple = (0.0,) * 6
    K_P: tuple = (1.0,) * 6
    K_D: tuple = (0.0,) * 6
    dt: float = 0.01
    iterations: int = 1
    integration: str = "instantaneous"
    velocity_decay: float = 1.0
    net_force: str = "full"
    feedback: str = "virtual"
    max_position_error: float = math.inf
    max_rotation_error: float = math.inf
    stiffness_frame: str = "base"
    nullspace_damping: float = 0.0
    joint_limit_margin: float = 0.0
    joint_limit_velocity: str = "drop"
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
        check(self.virtual_model in VIRTUAL_MODELS,
              f"virtual_model must be one of {VIRTUAL_MODELS}, got {self.virtual_model!r}")
        check(self.stiffness_frame in STIFFNESS_FRAMES,
              f"stiffness_frame must be one of {STIFFNESS_FRAMES}, got {self.stiffness_frame!r}")
        check(self.joint_limit_velocity in LIMIT_VELOCITIES,
              f"joint_limit_velocity must be one of {LIMIT_VELOCITIES}, got {self.joint_limit_velocity!r}")
        for name in ("gamma", "link_mass", "link_inertia", "dt", "max_force", "max_torque", "sdls_gamma_max"):
            v = getattr(self, name)
            check(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, f"{name} must be > 0, got {v!r}")
        for name in ("max_position_error", "max_rotation_error"):
            v = getattr(self, name)
            check(isinstance(v, (int, float)) and not math.isnan(v) and v > 0, f"{name} must be > 0 (inf: no clamp), "
                                                                                f"got {v!r}")
        v = self.velocity_decay
        check(isinstance(v, (int, float)) and 0 < v <= 1, f"velocity_decay must be in (0, 1], got {v!r}")
        # instantaneous integration restarts from q_dot = 0 every step: a decay would only rescale K_P
        check(v == 1 or self.integration != "instantaneous",
              f"velocity_decay {v!r} needs integration 'accumulating' or 'explicit', got 'instantaneous'")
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

    def inertia_model(self) -> VirtualModel | LinkMassModel:
        """The virtual model behind ``H`` that ``virtual_model`` names."""
        if self.virtual_model == "link_mass":
            return LinkMassModel(link_mass=self.link_mass, link_inertia=self.link_inertia)
        return VirtualModel(self.gamma)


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


# cartesian_controllers' shipped example gains (cartesian_controller_simulation/config/controller_manager.yaml)
_REF_P = (0.05, 0.05, 0.05, 1.5, 1.5, 1.5)
_REF_D = (0.005, 0.005, 0.005, 0.0, 0.0, 0.0)


def _reference(net_force: str, K, p, d, error_scale: float, iterations: int, link_mass: float,
               stiffness_frame: str, kw: dict) -> ControllerConfig:
    """The choices all of cartesian_controllers' controllers share (ForwardDynamicsSolver, controller base)."""
    if not (isinstance(error_scale, (int, float)) and math.isfinite(error_scale) and error_scale > 0):
        raise ValueError(f"error_scale must be a positive finite number, got {error_scale!r}")
    # its SpatialPDController computes error_scale * (p e + d (e - e_last) / dt) per axis: eq. 4.8 on f_n
    K_P = tuple(error_scale * v for v in _vec6("p", p))
    K_D = tuple(error_scale * v for v in _vec6("d", d))
    base = dict(mapping="fd", virtual_model="link_mass", link_mass=link_mass, K=K, D=0.0, K_P=K_P, K_D=K_D, dt=0.02,
                iterations=iterations, integration="explicit", velocity_decay=0.9, net_force=net_force,
                feedback="synchronized", max_position_error=1.0, max_rotation_error=1.0,
                stiffness_frame=stiffness_frame, joint_limit_margin=0.0, joint_limit_velocity="keep")
    return ControllerConfig(**{**base, **kw})


def reference_compliance_control(stiffness: float | tuple = (500.0, 500.0, 500.0, 20.0, 20.0, 20.0),
                                 p: float | tuple = _REF_P, d: float | tuple = _REF_D, error_scale: float = 0.5,
                                 iterations: int = 1, link_mass: float = 0.1, **kw) -> ControllerConfig:
    """cartesian_controllers' ``CartesianComplianceController`` (FZI, ROS 2 ``ros2`` branch) as a configuration of FDCC.

    Its choices: the ``link_mass`` virtual model, a fixed internal step ``dt = 0.02`` s, forward-Euler integration
    with the velocity decayed by 0.9 per step, ``synchronized`` feedback, the pose error clamped to 1 m and 1 rad,
    the stiffness diagonal in the controlled frame (``compliance_ref_link`` = C), ``D = 0``, and joint limits that
    clamp positions only. Its per-axis PD gains ``p``, ``d`` and ``error_scale`` become ``K_P = error_scale p`` and
    ``K_D = error_scale d`` on the net force. Defaults are the package's shipped example. ``kw`` overrides any
    :class:`ControllerConfig` field.

    Inputs differ from the reference's topics as follows: ``f^d`` is in base axes (the reference's
    ``hand_frame_control`` gives it in the end-effector frame), and the sensor wrench ``f`` is the one the end effector
    exerts (the reference adds the wrench that acts on the sensor, i.e. ``-f``).
    """
    return _reference("full", stiffness, p, d, error_scale, iterations, link_mass, "controlled", kw)


def reference_force_control(p: float | tuple = _REF_P, d: float | tuple = 0.0, error_scale: float = 0.5,
                            link_mass: float = 0.1, **kw) -> ControllerConfig:
    """cartesian_controllers' ``CartesianForceController``: :func:`reference_compliance_control` without the
    spring, ``f_n = f^d - f`` (eq. 4.10), one internal step per cycle; defaults from its shipped example."""
    return _reference("force", 0.0, p, d, error_scale, 1, link_mass, "base", kw)


def reference_motion_control(p: float | tuple = (1.0, 1.0, 1.0, 0.5, 0.5, 0.5), d: float | tuple = 0.0,
                             error_scale: float = 1.0, iterations: int = 10, link_mass: float = 0.1,
                             **kw) -> ControllerConfig:
    """cartesian_controllers' ``CartesianMotionController``: the clamped pose error is the net force
    (``f_n = dx``, eq. 4.9 with ``K = 1``), ``iterations`` internal steps per cycle; defaults from its shipped
    example."""
    return _reference("motion", 1.0, p, d, error_scale, iterations, link_mass, "base", kw)
