"""Forward Dynamics Compliance Control, Algorithm 1 of the thesis, batched over robots.

One :meth:`FDCC.step` is one control cycle for ``B`` robots of the same kind: from the targets
``x^d, x_dot^d, f^d`` and the measurements ``q, q_dot, f`` it returns the joint command ``q, q_dot`` for the
robots' inner position loops. Every internal iteration evaluates FK, the axis-angle pose error, the net
force ``f_n = f^d - f + K dx + D dx_dot`` (eq. 4.1), the PD law ``f_c = K_P f_n + K_D f_n_dot`` (eq. 4.8)
and the virtual forward dynamics ``q_ddot = H^-1 J^T f_c`` (eq. 4.3), then integrates over the fixed
virtual ``dt`` (Tables 4.2 / 4.3, or cartesian_controllers' forward Euler).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from assembly_common.pose import pose_from_matrix

from ..chain_model import ChainModel
from ..frames import controlled_frame, wrench_to_base
from ..mappings import make_mapping
from ..robot import Robot
from ..spd import solve_spd
from .config import ControllerConfig
from .fused_cycle import FusedCycle, fused_available
from .pose import pose_error
from .validate import Status, check_shapes, input_status


@dataclass(frozen=True)
class ControllerState:
    """Controller memory between cycles.

    Attributes:
        q: ``(B, n)`` last commanded joint positions (rad) — the virtual model's state.
        q_dot: ``(B, n)`` last commanded joint velocities (rad per virtual second).
        f_n: ``(B, 6)`` last net force (for ``f_n_dot`` of eq. 4.8).
        status: ``(B,)`` int8 :class:`~fdcc_batched.control.validate.Status` of the last cycle.
    """

    q: torch.Tensor
    q_dot: torch.Tensor
    f_n: torch.Tensor
    status: torch.Tensor


@dataclass(frozen=True)
class StepOutput:
    """Result of one control cycle: the command, diagnostics, and the next state.

    Attributes:
        q: ``(B, n)`` commanded joint positions (rad).
        q_dot: ``(B, n)`` commanded joint velocities (rad/s of virtual time).
        x: ``(B, 7)`` pose of the controlled frame at the cycle's start configuration.
        f_n: ``(B, 6)`` net force of the last internal iteration (N, N m).
        status: ``(B,)`` int8 status; non-OK robots repeat their previous command with zero velocity.
        state: the :class:`ControllerState` for the next cycle.
    """

    q: torch.Tensor
    q_dot: torch.Tensor
    x: torch.Tensor
    f_n: torch.Tensor
    status: torch.Tensor
    state: ControllerState


class FDCC:
    """Batched FDCC (or, with ``mapping != "fd"``, an admittance controller through JI/DLS/SDLS/JT).

    Two implementations compute the same commands (tested to 1e-9): the whole cycle as one Warp kernel
    (:class:`~fdcc_batched.control.fused_cycle.FusedCycle`; float64 robots, mapping ``fd`` or ``jt``) and the
    torch reference path (any dtype and mapping), whose kinematics come from :class:`ChainModel`.

    Args:
        robot: the robots' kinematics (dtype and device are used throughout).
        config: the controller parameters.
        fused: run the fused control kernel; ``None`` = whenever :func:`fused_available`, ``False`` = torch path.
        gains: per-robot overrides of ``K``, ``D``, ``K_P``, ``K_D``, each ``(B, 6)`` (gain sweeps in one batch).
        fused_kinematics: kinematics of the torch path and of :meth:`pose`: the fused Warp FK/J/H kernel
            (float64) or pytorch-kinematics (``False``); ``None`` = Warp whenever possible.
    """

    def __init__(self, robot: Robot, config: ControllerConfig, fused: bool | None = None,
                 gains: dict[str, torch.Tensor] | None = None, fused_kinematics: bool | None = None):
        self.robot = robot
        self.config = config
        kw = dict(dtype=robot.dtype, device=robot.device)
        self.chain = ChainModel(robot, config.inertia_model(), fused=fused_kinematics)
        params = {"fd": dict(gamma=config.gamma), "dls": dict(alpha=config.dls_alpha),
                  "sdls": dict(gamma_max=config.sdls_gamma_max)}.get(config.mapping, {})
        self.mapping = make_mapping(config.mapping, **params)
        self._K = torch.tensor(config.K, **kw)
        self._D = torch.tensor(config.D, **kw)
        self._K_P = torch.tensor(config.K_P, **kw)
        self._K_D = torch.tensor(config.K_D, **kw)
        for name, value in (gains or {}).items():
            if name not in ("K", "D", "K_P", "K_D"):
                raise ValueError(f"gains may override K, D, K_P, K_D; got {name!r}")
            ok = isinstance(value, torch.Tensor) and value.ndim == 2 and value.shape[1] == 6
            if not ok or value.dtype != robot.dtype or not bool(torch.isfinite(value).all()) or bool((value < 0).any()):
                raise ValueError(f"gains[{name!r}] must be a finite non-negative (B, 6) {robot.dtype} tensor, got "
                                 f"{getattr(value, 'shape', type(value))}")
            setattr(self, f"_{name}", value.to(robot.device))
        self._T_E_C = None if config.T_E_C is None else torch.tensor(config.T_E_C, **kw)
        self._T_E_S = None if config.T_E_S is None else torch.tensor(config.T_E_S, **kw)
        m = config.joint_limit_margin
        self._lo = robot.lower + m
        self._hi = robot.upper - m
        if bool((self._lo > self._hi).any()):
            raise ValueError(f"joint_limit_margin {m} rad leaves no room inside the limits of {robot.name}")
        if fused and not fused_available(robot, config):
            raise ValueError(f"the fused control kernel needs a float64 robot and mapping 'fd' or 'jt', got "
                             f"{robot.dtype} and mapping {config.mapping!r}")
        self.fused = fused_available(robot, config) if fused is None else bool(fused)
        self._cycle = FusedCycle(robot, config, self._lo, self._hi) if self.fused else None
        self._gains = tuple(g if g.ndim == 2 else g[None] for g in (self._K, self._D, self._K_P, self._K_D))

    def cycle_arguments(self) -> list:
        """The leading arguments (chain, parameters, limits, gains) of the fused cycle's Warp function
        :func:`~fdcc_batched.control.fused_cycle.cycle_func`, for a kernel that runs this controller's cycle inside
        its own loop; only for a fused controller."""
        if self._cycle is None:
            raise ValueError("cycle_arguments needs the fused control kernel (a float64 robot, mapping 'fd' or 'jt')")
        return self._cycle.leading_arguments(self._gains)

    def initial_state(self, q: torch.Tensor) -> ControllerState:
        """State at rest at the joint positions ``q`` ``(B, n)``."""
        q = self.robot.check_q(q)
        B = q.shape[0]
        return ControllerState(q=q.clone(), q_dot=torch.zeros_like(q),
                               f_n=torch.zeros(B, 6, dtype=q.dtype, device=q.device),
                               status=torch.zeros(B, dtype=torch.int8, device=q.device))

    def pose(self, q: torch.Tensor) -> torch.Tensor:
        """Pose ``(B, 7)`` of the controlled frame at ``q`` ``(B, n)``."""
        T, J, _ = self.chain(q)
        return pose_from_matrix(controlled_frame(T, J, self._T_E_C)[0])

    def step(self, state: ControllerState, x_d: torch.Tensor, x_dot_d: torch.Tensor, f_d: torch.Tensor,
             q: torch.Tensor, q_dot: torch.Tensor, f: torch.Tensor) -> StepOutput:
        """One control cycle of Algorithm 1 for all robots.

        Args:
            state: from :meth:`initial_state` or the previous step.
            x_d: ``(B, 7)`` target pose of the controlled frame C (base frame), ``[p, qw, qx, qy, qz]``.
            x_dot_d: ``(B, 6)`` target twist ``[v, omega]`` of C (m/s, rad/s), base frame.
            f_d: ``(B, 6)`` target wrench the end effector should exert, base axes about C (N, N m).
            q / q_dot: ``(B, n)`` measured joint positions (rad) and velocities (rad/s).
            f: ``(B, 6)`` measured sensor wrench, the wrench the end effector exerts on its surroundings,
                in the sensor frame S about its origin.

        Returns:
            :class:`StepOutput`; robots with bad inputs (NaN/inf, non-unit quaternion, ``q`` out of range,
            wrench beyond the configured maximum) get a non-zero status and hold their last command.
        """
        cfg = self.config
        if not isinstance(state, ControllerState):
            raise TypeError(f"state must be a ControllerState (from initial_state or a previous step), got "
                            f"{type(state).__name__}")
        n = self.robot.dof
        if not isinstance(state.q, torch.Tensor) or state.q.ndim != 2 or state.q.shape[0] < 1:
            raise ValueError(f"state.q must be a (B, {n}) tensor, got {getattr(state.q, 'shape', type(state.q))}")
        B = state.q.shape[0]
        check_shapes(B, n, self.robot.dtype, self.robot.device, state_q=state.q, state_q_dot=state.q_dot,
                     state_f_n=state.f_n, x_d=x_d, x_dot_d=x_dot_d, f_d=f_d, q=q, q_dot=q_dot, f=f)
        if self._cycle is not None:
            for name, g in zip(("K", "D", "K_P", "K_D"), self._gains):
                if g.shape[0] not in (1, B):
                    raise ValueError(f"gains[{name!r}] has {g.shape[0]} rows for a batch of {B} robots")
            q_out, qd_out, f_n_out, x0, status = self._cycle(self._gains, (state.q, state.q_dot, state.f_n),
                                                             (x_d, x_dot_d, f_d, q, q_dot, f))
            new_state = ControllerState(q=q_out, q_dot=qd_out, f_n=f_n_out, status=status)
            return StepOutput(q=q_out, q_dot=qd_out, x=x0, f_n=f_n_out, status=status, state=new_state)
        status = input_status(x_d, x_dot_d, f_d, q, q_dot, f, self.robot.lower, self.robot.upper,
                              cfg.q_tolerance, cfg.max_force, cfg.max_torque)
        ok = (status == Status.OK)[:, None]
        # bad rows compute on harmless stand-ins (their result is discarded) so NaN never enters the batch
        unit = torch.zeros_like(x_d)
        unit[:, 3] = 1.0
        x_d = torch.where(ok, x_d, unit)
        x_dot_d, f_d, f = (torch.where(ok, t, torch.zeros_like(t)) for t in (x_dot_d, f_d, f))
        qi = torch.where(ok, q, state.q) if cfg.feedback in ("measured", "synchronized") else state.q
        if cfg.feedback == "measured":
            qdi = torch.where(ok, q_dot, torch.zeros_like(q_dot))
        else:
            qdi = state.q_dot
        # x_dot = J q_dot (step 3) sees this velocity in every scheme; instantaneous integration restarts
        # from q_dot = 0 only when it integrates (step 12, in _iterate)
        qi = torch.minimum(torch.maximum(qi, self._lo), self._hi)
        # cartesian_controllers' end-effector pose is refreshed only after a simulated step, so its first pose
        # error of a cycle is taken at the last command although H, J and the integration start from measured q
        T_err = self._controlled_pose(state.q) if cfg.feedback == "synchronized" else None
        f_prev = state.f_n
        x0 = None
        for _ in range(cfg.iterations):
            qi, qdi, f_n, x = self._iterate(qi, qdi, x_d, x_dot_d, f_d, f, f_prev, T_err)
            x0 = x if x0 is None else x0
            f_prev = f_n
            T_err = None
        q_out = torch.where(ok, qi, state.q)
        qd_out = torch.where(ok, qdi, torch.zeros_like(qdi))
        f_n_out = torch.where(ok, f_prev, state.f_n)
        new_state = ControllerState(q=q_out, q_dot=qd_out, f_n=f_n_out, status=status)
        return StepOutput(q=q_out, q_dot=qd_out, x=x0, f_n=f_n_out, status=status, state=new_state)

    def _controlled_pose(self, q: torch.Tensor) -> torch.Tensor:
        """``T_B_C`` ``(B, 4, 4)`` at ``q`` ``(B, n)``."""
        T_E, J_E, _ = self.chain(q)
        return controlled_frame(T_E, J_E, self._T_E_C)[0]

    def _pose_error(self, x_d: torch.Tensor, T: torch.Tensor) -> torch.Tensor:
        """Algorithm 1 steps 4-6, ``(B, 6)``, with the position and rotation parts clamped to the configured norms."""
        cfg = self.config
        e = pose_error(x_d, T)
        for sl, bound in ((slice(0, 3), cfg.max_position_error), (slice(3, 6), cfg.max_rotation_error)):
            if math.isfinite(bound):
                norm = torch.linalg.vector_norm(e[:, sl], dim=-1, keepdim=True)
                e[:, sl] = torch.where(norm > bound, e[:, sl] * (bound / norm), e[:, sl])
        return e

    def _in_stiffness_frame(self, gain: torch.Tensor, v: torch.Tensor, R_C: torch.Tensor) -> torch.Tensor:
        """``gain v`` ``(B, 6)`` for a diagonal ``gain`` ``(6,)`` or ``(B, 6)`` in the stiffness frame (``R diag R^T`` per
        block, ``R_C`` ``(B, 3, 3)``)."""
        if self.config.stiffness_frame == "base":
            return gain * v
        Rt = R_C.transpose(-1, -2)
        out = []
        for sl in (slice(0, 3), slice(3, 6)):
            local = (Rt @ v[:, sl, None])[..., 0]
            out.append((R_C @ (gain[..., sl] * local)[..., None])[..., 0])
        return torch.cat(out, dim=-1)

    def _iterate(self, q, q_dot, x_d, x_dot_d, f_d, f_S, f_n_prev, T_err=None):
        """One internal iteration (Algorithm 1, steps 2-13) from ``q``, ``q_dot`` ``(B, n)``; the pose error is taken
        at ``T_err`` ``(B, 4, 4)`` if given (``synchronized`` feedback), else at ``q``."""
        cfg = self.config
        T_E, J_E, H = self.chain(q)
        T, J = controlled_frame(T_E, J_E, self._T_E_C)
        R_C = T[:, :3, :3]
        if cfg.net_force == "force":
            f_n = f_d - wrench_to_base(f_S, T_E, self._T_E_S, T[:, :3, 3])
            f_n = f_n - self._in_stiffness_frame(self._D, (J @ q_dot[..., None])[..., 0], R_C)
        else:
            f_n = self._in_stiffness_frame(self._K, self._pose_error(x_d, T if T_err is None else T_err), R_C)
            if cfg.net_force == "full":
                x_dot = (J @ q_dot[..., None])[..., 0]
                f_n = (f_n + f_d - wrench_to_base(f_S, T_E, self._T_E_S, T[:, :3, 3])
                       + self._in_stiffness_frame(self._D, x_dot_d - x_dot, R_C))
        f_c = self._K_P * f_n + self._K_D * (f_n - f_n_prev) / cfg.dt
        if cfg.mapping == "fd" and q.dtype == torch.float64:
            q_ddot = solve_spd(H, (J.transpose(-1, -2) @ f_c[..., None])[..., 0], backend="warp")  # eq. 4.3
        else:
            q_ddot = self.mapping.joint_acceleration(J, f_c, H)
        if cfg.nullspace_damping > 0 and q.shape[1] > 6:
            # (I - J^+ J) q_dot removes only the self-motion that the accumulating scheme never damps
            proj = q_dot - (torch.linalg.pinv(J) @ (J @ q_dot[..., None]))[..., 0]
            q_ddot = q_ddot - cfg.nullspace_damping * proj
        if cfg.integration == "explicit":
            # forward Euler as in cartesian_controllers: the position moves by the velocity of the previous step
            q_new = q + q_dot * cfg.dt
            q_dot = cfg.velocity_decay * (q_dot + q_ddot * cfg.dt)
        else:
            q_dot = (q_dot if cfg.integration == "accumulating" else torch.zeros_like(q_dot)) + q_ddot * cfg.dt
            if cfg.velocity_decay != 1.0:
                q_dot = cfg.velocity_decay * q_dot
            q_new = q + q_dot * cfg.dt
        q_lim = torch.minimum(torch.maximum(q_new, self._lo), self._hi)
        if cfg.joint_limit_velocity == "drop":
            # at a limit the velocity into it is dropped; the tangential joints keep theirs
            q_dot = torch.where(q_lim != q_new, torch.zeros_like(q_dot), q_dot)
        return q_lim, q_dot, f_n, pose_from_matrix(T)
