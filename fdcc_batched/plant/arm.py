"""A batch of simulated motion-actuated arms with a wrist force-torque sensor (the FDCC control plant)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from ..chain_model import ChainModel
from ..frames import wrench_to_sensor
from ..robot import Robot
from ..virtual_model import VirtualModel
from .contact import SurfaceConfig, ToolContact
from .servo import ServoConfig, ServoState, servo_init, servo_step

# command rates of the thesis' robot interfaces (Hz), section 5.2 and Table 5.1
CONTROL_RATES_HZ = {"ur10": 125.0, "ur10e": 500.0, "lwa4p": 100.0, "kr16_2": 83.3}


@dataclass(frozen=True)
class PlantConfig:
    """The simulated robot cell.

    Attributes:
        rate_hz: command rate of the robot interface (Hz); see :data:`CONTROL_RATES_HZ`.
        servo: inner joint position loops.
        surface: a stiff frictional surface, or ``None`` for free space.
        tool_points: ``(K, 3)`` tool contact points in the end-effector frame E (m).
        handle: point (m, in E) where the person's force acts.
        T_E_S: sensor frame S in E (4x4), ``None`` = E.
        force_noise / torque_noise: standard deviation of the sensor's white noise (N, N m).
        seed: seed of the sensor noise generator.
    """

    rate_hz: float = 125.0
    servo: ServoConfig = field(default_factory=ServoConfig)
    surface: SurfaceConfig | None = None
    tool_points: tuple = ((0.0, 0.0, 0.0),)
    handle: tuple = (0.0, 0.0, 0.0)
    T_E_S: tuple | None = None
    force_noise: float = 0.0
    torque_noise: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz!r}")
        if self.force_noise < 0 or self.torque_noise < 0:
            raise ValueError(f"sensor noise must be >= 0, got {self.force_noise!r}, {self.torque_noise!r}")
        if np.asarray(self.handle, float).shape != (3,):
            raise ValueError(f"handle must be a 3-vector in m, got {self.handle!r}")

    @property
    def period(self) -> float:
        """Control period (s)."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class Measurement:
    """What the controller sees after a cycle.

    Attributes:
        q / q_dot: ``(B, n)`` joint encoders (rad, rad/s).
        f: ``(B, 6)`` sensor wrench, exerted by the tool on its surroundings, in S about S (N, N m).
        f_contact: ``(B, 6)`` noise-free surface wrench on the tool, base axes about E (N, N m).
        gap: ``(B,)`` smallest tool-surface distance (m; negative in contact); ``inf`` without a surface.
        T_B_E: ``(B, 4, 4)`` actual end-effector pose.
    """

    q: torch.Tensor
    q_dot: torch.Tensor
    f: torch.Tensor
    f_contact: torch.Tensor
    gap: torch.Tensor
    T_B_E: torch.Tensor


class SimulatedArm:
    """``B`` motion-actuated arms of one kind: :meth:`step` sends joint commands, returns measurements.

    Args:
        robot: the arm's kinematics (dtype, device).
        config: the cell.
        q0: ``(B, n)`` start joint positions (rad).
        surface_stiffness: ``(B,)`` per-robot effective contact stiffness (N/m), overriding the surface's.
    """

    def __init__(self, robot: Robot, config: PlantConfig, q0: torch.Tensor,
                 surface_stiffness: torch.Tensor | None = None):
        self.robot = robot
        self.config = config
        q0 = robot.check_q(q0)
        kw = dict(dtype=robot.dtype, device=robot.device)
        self.chain = ChainModel(robot, VirtualModel(1.0))
        self.contact = None if config.surface is None else ToolContact(config.surface, config.tool_points, robot.device)
        self._k = surface_stiffness
        vel = torch.as_tensor(robot.spec.velocity, **kw)
        self._vmax = torch.where(torch.isfinite(vel), vel, torch.full_like(vel, 10.0))
        self._handle = torch.as_tensor(config.handle, **kw)
        self._T_E_S = None if config.T_E_S is None else torch.as_tensor(config.T_E_S, **kw)
        self._gen = torch.Generator(device=robot.device).manual_seed(config.seed)
        self.servo: ServoState = servo_init(q0, config.servo)
        self.time = 0.0

    def measure(self, person_force: torch.Tensor | None = None) -> Measurement:
        """Sensor and encoder readings now; ``person_force`` ``(B, 3)`` or ``(3,)`` (N, base frame) at the handle."""
        q, qd = self.servo.q, self.servo.q_dot
        B = q.shape[0]
        T, J, _ = self.chain(q)
        twist = (J @ qd[..., None])[..., 0]
        kw = dict(dtype=q.dtype, device=q.device)
        if self.contact is not None:
            w_on_tool, gap = self.contact.wrench(T, twist, self._k)
        else:
            w_on_tool = torch.zeros(B, 6, **kw)
            gap = torch.full((B,), math.inf, **kw)
        total = w_on_tool.clone()
        if person_force is not None:
            F = torch.as_tensor(person_force, **kw).expand(B, 3)
            r = (T[:, :3, :3] @ self._handle)
            total = total + torch.cat([F, torch.linalg.cross(r, F, dim=-1)], dim=-1)
        # the sensor reads what the tool exerts on its surroundings: the reaction of the wrench on it
        f = wrench_to_sensor(-total, T[:, :3, 3], T, self._T_E_S)
        if self.config.force_noise > 0 or self.config.torque_noise > 0:
            noise = torch.randn(B, 6, generator=self._gen, **kw)
            f = f + noise * torch.tensor([self.config.force_noise] * 3 + [self.config.torque_noise] * 3, **kw)
        return Measurement(q=q.clone(), q_dot=qd.clone(), f=f, f_contact=w_on_tool, gap=gap, T_B_E=T)

    def step(self, q_cmd: torch.Tensor) -> None:
        """Receive the joint command ``q_cmd`` ``(B, n)`` (rad) and advance one control period."""
        self.robot.check_q(q_cmd, "q_cmd")
        self.servo = servo_step(self.servo, q_cmd, self.config.period, self.config.servo, self.robot.lower,
                                self.robot.upper, self._vmax)
        self.time += self.config.period
