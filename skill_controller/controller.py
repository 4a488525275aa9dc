"""The skill controller (thesis Fig. 4.7, section 3.4): a learned skill on top of batched FDCC.

Two clocks (``../shared/design.md``). Every skill tick (e.g. 5 Hz for the toy brick, 8 Hz for the satellite
module) the controller builds the skill's inputs from the robot: ``x`` and ``x_dot`` of A in O from forward
kinematics, the grasp ``T_E_A`` and its *belief* of ``T_B_O`` (eq. 3.27/3.28), ``f_h_prev`` its own last
command; it queries the skill and holds the wrench. Every control cycle FDCC (Algorithm 1, the fused cycle)
runs free force control at the robot's rate with the controlled frame C = A:

    f_n = f^d - f - D x_dot_A,    f^d = R_B_O f_h  (eq. 3.25's wrench, expressed at A)

with accumulating integration, so that at steady state ``x_dot_A = (f^d - f) / D``. With ``D`` the damping
``(d_lin, d_rot)`` of the free-part simulator the skill learned in (eq. 3.7), the held part responds in
free space as the free part did, and in contact the sensor reading takes the contact wrench's place.
``K_P = m / (tau D)`` sets the virtual model's response time ``tau`` (its end-effector mass ``m`` = 1 kg,
inertia 1 kg m², eq. 5.1). Section 5.3.3's scalings: ``intensity`` multiplies the skill's wrench (the
skill is fed back its unscaled output), ``time_scale`` ``s`` stretches the strategy in time: ticks ``s``
times longer, ``D`` ``s`` times larger (motion ``s`` times slower), and the skill sees ``s x_dot``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import torch

from assembly_common.batch import clip_norm
from assembly_common.pose import matrix_from_pose, quat_from_rotvec
from fdcc_batched.control.config import free_force_control
from fdcc_batched.control.controller import FDCC, ControllerState
from skill_model.model import SkillModel
from skill_model.policy import MODES, SkillPolicy
from skill_model.window_policy import WindowedSkillPolicy
from warp_assembly.tasks.base import AssemblyTask

from .frames import part_pose, part_twist, skill_wrench_to_base
from .plant import ArmHeldPlant, Measurement

F64 = torch.float64
SIM_FRAME_S = 0.01  # the demonstrations' frame period: a checkpoint's stride counts these


@dataclass(frozen=True)
class SkillControllerConfig:
    """Parameters of :class:`SkillController`.

    Attributes:
        skill_rate_hz: skill inference rate (Hz); ``None`` = the rate the skill was trained at
            (``100 Hz / stride``), rounded to a whole number of control cycles (within 5 %: a UR10 at 125 Hz
            ticks a 10 Hz skill every 12 cycles, 10.4 Hz).
        intensity: scale of the skill's wrench, a scalar or 6 values per axis (section 5.3.3).
        time_scale: ``s >= 1`` slows the strategy down ``s`` times (section 5.3.3).
        response_time: time constant ``tau`` (s) of FDCC's virtual dynamics towards the damped steady twist.
        gamma: end-effector dominance of the virtual model (eq. 4.7).
        mode / noise_scale: how the skill's mixture is used (:class:`~skill_model.policy.SkillPolicy`).
        window: ``None`` carries the skill's state through the trial (the thesis); ``W`` re-encodes the last ``W``
            skill ticks' rows from a zero state at every tick, ``N + 1`` being its training windows
            (:class:`~skill_model.window_policy.WindowedSkillPolicy`).
        clip_wrench: bound the applied wrench to the task's teach-device limits, as in the simulator.
        belief_position_error / belief_angle_error: localisation error of ``T_B_O`` (m, rad): each world's
            belief is off by a uniformly random direction and a magnitude uniform up to these.
        seed: seeds the belief errors and the skill's sampling.
    """

    skill_rate_hz: float | None = None
    intensity: float | tuple = 1.0
    time_scale: float = 1.0
    response_time: float = 0.005
    gamma: float = 100.0
    mode: str = "sample"
    noise_scale: float = 0.5
    window: int | None = None
    clip_wrench: bool = True
    belief_position_error: float = 2.0e-4
    belief_angle_error: float = math.radians(0.1)
    seed: int = 0

    def __post_init__(self):
        def positive(name):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"SkillControllerConfig.{name} must be a finite value > 0, got {v!r}")

        for name in ("response_time", "gamma"):
            positive(name)
        if self.skill_rate_hz is not None:
            positive("skill_rate_hz")
        if not (isinstance(self.time_scale, (int, float)) and math.isfinite(self.time_scale) and self.time_scale >= 1.0):
            raise ValueError(f"SkillControllerConfig.time_scale must be >= 1, got {self.time_scale!r}")
        inten = np.broadcast_to(np.asarray(self.intensity, dtype=float), (6,)) if np.ndim(self.intensity) == 0 \
            else np.asarray(self.intensity, dtype=float)
        if inten.shape != (6,) or not np.all(np.isfinite(inten)) or np.any(inten <= 0):
            raise ValueError(f"SkillControllerConfig.intensity must be > 0, a scalar or 6 values, got {self.intensity!r}")
        object.__setattr__(self, "intensity", tuple(float(v) for v in inten))
        if self.window is not None and (isinstance(self.window, bool) or not isinstance(self.window, int)
                                        or self.window < 1):
            raise ValueError(f"SkillControllerConfig.window must be None or a positive number of ticks, got "
                             f"{self.window!r}")
        if self.mode not in MODES:
            raise ValueError(f"SkillControllerConfig.mode must be one of {MODES}, got {self.mode!r}")
        for name in ("belief_position_error", "belief_angle_error"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"SkillControllerConfig.{name} must be finite and >= 0, got {v!r}")


def belief_errors(n: int, position: float, angle: float, generator: torch.Generator) -> torch.Tensor:
    """``(n, 4, 4)`` random rigid errors: uniform directions, magnitudes uniform in ``[0, position]`` m and
    ``[0, angle]`` rad."""
    def vectors(scale):
        d = torch.randn(n, 3, generator=generator, dtype=F64)
        d = d / d.norm(dim=1, keepdim=True).clamp_min(1e-12)
        return d * torch.rand(n, 1, generator=generator, dtype=F64) * scale

    p, r = vectors(position), vectors(angle)
    return matrix_from_pose(torch.cat([p, quat_from_rotvec(r)], dim=1))


class SkillWrenchFDCC:
    """FDCC in free force control that applies skill wrenches ``f_h`` (A_o) to the held part (module docstring).

    Args:
        plant: the arms (robot, rate, grasp and sensor frame).
        damping: ``(d_lin, d_rot)`` (N s/m, N m s/rad) of the free-part simulator to reproduce (eq. 3.7).
        T_B_O: ``(B, 4, 4)`` the controller's belief of the passive part's pose.
        response_time: time constant (s) of the virtual dynamics; raised to 2.5 control periods at least.
        gamma: end-effector dominance of the virtual model (eq. 4.7).
    """

    def __init__(self, plant: ArmHeldPlant, damping: tuple[float, float], T_B_O: torch.Tensor,
                 response_time: float = 0.005, gamma: float = 100.0):
        d_lin, d_rot = (float(v) for v in damping)
        if not (d_lin > 0 and d_rot > 0 and math.isfinite(d_lin) and math.isfinite(d_rot)):
            raise ValueError(f"damping must be two finite values > 0 (N s/m, N m s/rad), got {damping!r}")
        B = plant.num_worlds
        kw = dict(dtype=F64, device=plant.device)
        if T_B_O.shape != (B, 4, 4):
            raise ValueError(f"T_B_O must have shape ({B}, 4, 4), got {tuple(T_B_O.shape)}")
        self.plant, self.T_B_O = plant, T_B_O.to(**kw)
        # In contact the force loop closes through the coupling: per cycle the command moves k T / D of the
        # way to the force balance. Above ~1 (with a cycle of latency and the servo's lag) it overshoots and
        # rings; measured: UR10 at 125 Hz with the toy skill's d_rot = 5 N m s (gain 3.2) over-stretches the
        # coupling in most trials, the UR10e at 500 Hz (0.8) does not. time_scale raises D and lowers it.
        c = plant.cell.coupling
        self.loop_gain = plant.period * max(c.k_lin / d_lin, c.k_rot / d_rot)
        if self.loop_gain > 1.0:
            warnings.warn(f"force-loop gain k T / D = {self.loop_gain:.2f} > 1 at {plant.rate_hz:g} Hz with coupling "
                          f"({c.k_lin:g} N/m, {c.k_rot:g} N m/rad) and damping ({d_lin:g}, {d_rot:g}): contact may ring "
                          f"or over-stretch the coupling; raise time_scale to about {self.loop_gain:.1f}", stacklevel=2)
        # dt / tau <= 0.4 keeps the explicitly integrated damping well inside its stability bound of 2
        self.response_time = max(float(response_time), 2.5 * plant.period)
        tau = self.response_time
        D = (d_lin,) * 3 + (d_rot,) * 3
        K_P = (1.0 / (tau * d_lin),) * 3 + (1.0 / (tau * d_rot),) * 3
        T_E_S = None if plant.T_E_S is None else plant.T_E_S.cpu().numpy()
        cfg = free_force_control(K_P=K_P, D=D, dt=plant.period, integration="accumulating", gamma=gamma,
                                 T_E_C=plant.T_E_A.cpu().numpy(), T_E_S=T_E_S)
        self.fdcc = FDCC(plant.robot, cfg)
        self._x_d = torch.zeros(B, 7, **kw)
        self._x_d[:, 3] = 1.0
        self._zeros = torch.zeros(B, 6, **kw)
        self.state: ControllerState | None = None

    def reset(self, q0: torch.Tensor) -> None:
        """All robots at rest at ``q0`` ``(B, dof)``."""
        self.state = self.fdcc.initial_state(q0)

    def target(self, f_h: torch.Tensor) -> torch.Tensor:
        """FDCC's target wrench ``f^d`` ``(B, 6)`` (base axes, about A) for the skill wrench ``f_h`` ``(B, 6)``."""
        return skill_wrench_to_base(f_h.to(F64), self.T_B_O)

    def step(self, m: Measurement, f_h: torch.Tensor) -> torch.Tensor:
        """Joint command ``(B, dof)`` (rad) applying ``f_h`` ``(B, 6)`` (N, N m; A_o axes about A) this cycle."""
        out = self.fdcc.step(self.state, self._x_d, self._zeros, self.target(f_h), m.q, m.q_dot, m.f)
        self.state = out.state
        return out.q

    @property
    def status(self) -> torch.Tensor:
        """``(B,)`` int8 FDCC status of the last cycle (:class:`~fdcc_batched.control.validate.Status`)."""
        return self.state.status


class SkillController:
    """Drives ``plant.num_worlds`` arms with one skill through FDCC (module docstring).

    Args:
        model: a trained skill (``skill_model.checkpoint.load_skill_model``), trained in the free-part
            simulator of ``task``; it must take the full inputs ``x, x_dot, f_h``.
        task: the task the skill was trained on; its ``sim_params`` give the damping to reproduce.
        plant: the arms (their robot, rate, grasp and sensor frame).
        config: the controller parameters.
    """

    def __init__(self, model: SkillModel, task: AssemblyTask, plant: ArmHeldPlant,
                 config: SkillControllerConfig = SkillControllerConfig()):
        feats = tuple(model.config.features)
        if feats != ("x", "x_dot", "f_h"):
            raise ValueError(f"a skill controller feeds the skill x, x_dot and f_h; this skill was trained on "
                             f"features {feats}")
        if plant.task.name != task.name:
            raise ValueError(f"the plant holds a {plant.task.name!r} part but the skill is for {task.name!r}")
        self.task, self.plant, self.config = task, plant, config
        B = plant.num_worlds
        self.device = plant.device
        kw = dict(dtype=F64, device=self.device)
        s = float(config.time_scale)
        rate = config.skill_rate_hz if config.skill_rate_hz is not None else 1.0 / (SIM_FRAME_S * model.config.stride)
        rate = rate / s
        cycles = plant.rate_hz / rate
        self.tick_cycles = max(int(round(cycles)), 1)
        if abs(self.tick_cycles - cycles) > 0.05 * cycles:
            raise ValueError(f"a skill rate of {rate:g} Hz is not within 5 % of a whole number of {plant.rate_hz:g} Hz "
                             f"cycles; choose skill_rate_hz = {plant.rate_hz:g} / k for an integer k")
        self.skill_rate_hz = plant.rate_hz / self.tick_cycles
        kwargs = dict(mode=config.mode, hold=1, strength=1.0, noise_scale=config.noise_scale, seed=config.seed,
                      device=self.device)
        self.policy = (SkillPolicy(model, B, **kwargs) if config.window is None
                       else WindowedSkillPolicy(model, B, config.window, **kwargs))
        gen = torch.Generator().manual_seed(int(config.seed) + 0xB0)
        self.T_B_O_belief = (plant.T_B_O.cpu() @ belief_errors(B, config.belief_position_error,
                                                                config.belief_angle_error, gen)).to(**kw)
        self.wrench = SkillWrenchFDCC(plant, (task.sim_params.d_lin * s, task.sim_params.d_rot * s),
                                      self.T_B_O_belief, config.response_time, config.gamma)
        self._intensity = torch.tensor(config.intensity, dtype=torch.float32, device=self.device)
        self.f_h = torch.zeros(B, 6, dtype=torch.float32, device=self.device)
        self.cycle = 0

    def reset(self, q0: torch.Tensor) -> None:
        """Start all worlds at rest at the joint positions ``q0`` ``(B, dof)``, the skill's memory cleared."""
        self.wrench.reset(q0)
        self.policy.reset()
        self.f_h.zero_()
        self.cycle = 0

    def skill_inputs(self, T_B_E: torch.Tensor, twist_E: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``x`` ``(B, 7)`` and ``x_dot`` ``(B, 6)`` of A in O as the controller believes them (eq. 3.27/3.28), from
        the flange pose ``T_B_E`` ``(B, 4, 4)`` and twist ``twist_E`` ``(B, 6)`` (:class:`Measurement`)."""
        x = part_pose(T_B_E, self.plant.T_E_A, self.T_B_O_belief)
        x_dot = part_twist(T_B_E, twist_E, self.plant.T_E_A, self.T_B_O_belief) * self.config.time_scale
        return x, x_dot

    def tick(self, T_B_E: torch.Tensor, twist_E: torch.Tensor) -> None:
        """The skill's tick: a new wrench :attr:`f_h` from the flange pose and twist (:meth:`skill_inputs`), held
        until the next tick."""
        x, x_dot = self.skill_inputs(T_B_E, twist_E)
        f_prev = self.f_h / self._intensity
        # a world whose inputs are not finite gets no new wrench (FDCC flags it through its sensor)
        pred = self.policy.act(x.float(), x_dot.float(), torch.nan_to_num(f_prev))
        f_h = pred * self._intensity
        if self.config.clip_wrench:
            f_h = torch.cat([clip_norm(f_h[:, :3], self.task.force_limit),
                             clip_norm(f_h[:, 3:], self.task.torque_limit)], dim=1)
        self.f_h = f_h

    def step(self, m: Measurement) -> torch.Tensor:
        """One control cycle from the measurement ``m``: returns the joint command ``(B, dof)`` (rad)."""
        if self.cycle % self.tick_cycles == 0:
            self.tick(m.T_B_E, m.twist_E)
        self.cycle += 1
        return self.wrench.step(m, self.f_h)

    @property
    def status(self) -> torch.Tensor:
        """``(B,)`` int8 FDCC status of the last cycle (:class:`~fdcc_batched.control.validate.Status`)."""
        return self.wrench.status
