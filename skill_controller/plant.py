"""The arm-held assembly plant: ``B`` motion-actuated arms, each holding the active part at its flange.

Per control period (the robot's rate, e.g. 500 Hz for a UR10e) the joint servos of
:mod:`fdcc_batched.plant.servo` (latency, bandwidth, limits) move the flange; forward kinematics puts the
coupling target ``T_O_A* = T_O_B T_B_E(q) T_E_A`` (eq. 3.27 through the *true* passive pose); the
``warp_assembly`` frame kernel advances the held part one period with its real mass, the series
compliance to that target inside the implicit step (:mod:`warp_assembly.sim.coupling`) and exactly the
task's contact (samples, SDFs, friction). The wrist sensor reads the coupling wrench. Zero gravity, as
in the thesis' simulator (section 3.2.2): neither the part's weight nor the arm's enters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import torch
import warp as wp

from assembly_common.pose import matrix_from_pose, pose_from_matrix, quat_from_rotvec
from fdcc_batched.chain_model import ChainModel
from fdcc_batched.control.config import motion_tracking
from fdcc_batched.control.controller import FDCC
from fdcc_batched.plant.arm import CONTROL_RATES_HZ
from fdcc_batched.plant.servo import ServoConfig, ServoState, servo_init, servo_step
from fdcc_batched.robot import Robot, load_robot
from fdcc_batched.virtual_model import VirtualModel
from warp_assembly.sim import AssemblySim
from warp_assembly.sim.coupling import CouplingConfig
from warp_assembly.tasks.base import AssemblyTask

from .frames import invert
from .sensor import SensorConfig, WristSensor

F64 = torch.float64


@wp.func
def held_target(T_O_B: wp.mat44d, T_E_A: wp.mat44d, T_B_E: wp.mat44d, tw: wp.spatial_vectord,
                x_out: wp.array2d(dtype=wp.float32), x_dot_out: wp.array2d(dtype=wp.float32), i: int):
    """Coupling target of world ``i`` from its flange pose ``T_B_E`` and twist ``tw`` (base axes, at E): pose
    ``T_O_B T_B_E T_E_A`` (eq. 3.27) and twist of A (eq. 3.28) in O, as float32 rows of ``x_out`` / ``x_dot_out``."""
    T = T_O_B * T_B_E * T_E_A
    R = wp.mat33d(T[0, 0], T[0, 1], T[0, 2], T[1, 0], T[1, 1], T[1, 2], T[2, 0], T[2, 1], T[2, 2])
    q = wp.quat_from_matrix(R)
    sign = wp.float64(1.0)
    if q[3] < wp.float64(0.0):
        sign = wp.float64(-1.0)
    x_out[i, 0] = wp.float32(T[0, 3])
    x_out[i, 1] = wp.float32(T[1, 3])
    x_out[i, 2] = wp.float32(T[2, 3])
    x_out[i, 3] = wp.float32(sign * q[3])
    x_out[i, 4] = wp.float32(sign * q[0])
    x_out[i, 5] = wp.float32(sign * q[1])
    x_out[i, 6] = wp.float32(sign * q[2])
    R_B_E = wp.mat33d(T_B_E[0, 0], T_B_E[0, 1], T_B_E[0, 2], T_B_E[1, 0], T_B_E[1, 1], T_B_E[1, 2], T_B_E[2, 0],
                      T_B_E[2, 1], T_B_E[2, 2])
    R_O_B = wp.mat33d(T_O_B[0, 0], T_O_B[0, 1], T_O_B[0, 2], T_O_B[1, 0], T_O_B[1, 1], T_O_B[1, 2], T_O_B[2, 0],
                      T_O_B[2, 1], T_O_B[2, 2])
    r = R_B_E * wp.vec3d(T_E_A[0, 3], T_E_A[1, 3], T_E_A[2, 3])
    w = wp.spatial_bottom(tw)
    v = R_O_B * (wp.spatial_top(tw) + wp.cross(w, r))
    w = R_O_B * w
    for k in range(3):
        x_dot_out[i, k] = wp.float32(v[k])
        x_dot_out[i, 3 + k] = wp.float32(w[k])


@wp.kernel
def held_target_kernel(
    # Model:
    T_O_B: wp.mat44d,
    T_E_A: wp.mat44d,
    # Data in:
    T_B_E_in: wp.array(dtype=wp.mat44d),
    twist_E_in: wp.array(dtype=wp.spatial_vectord),
    # Data out:
    x_out: wp.array2d(dtype=wp.float32),
    x_dot_out: wp.array2d(dtype=wp.float32),
):
    """Coupling target (:func:`held_target`) of each world."""
    i = wp.tid()
    held_target(T_O_B, T_E_A, T_B_E_in[i], twist_E_in[i], x_out, x_dot_out, i)


@wp.func
def sensor_wrench(w_B: wp.spatial_vectord, T_B_E: wp.mat44d, T_E_A: wp.mat44d, T_E_S: wp.mat44d,
                  has_T_E_S: int) -> wp.spatial_vectord:
    """The flange's wrench on the tool ``w_B`` (base axes, about A's origin) in the sensor frame S about its
    origin (``fdcc_batched.frames.wrench_to_sensor``; S = E unless ``has_T_E_S``).

    Every product sum runs from zero, left to right, as torch's small matrix products do, so the fused arm loop
    and the step-by-step path read the same sensor to the bit; the lever-arm cross product is the plain one
    (torch's own cross is FMA-contracted on AVX2 CPUs, which made the readings depend on the CPU)."""
    zero = wp.float64(0.0)
    T_B_S = T_B_E
    if has_T_E_S != 0:
        for i in range(4):
            for j in range(4):
                acc = zero
                for k in range(4):
                    acc = acc + T_B_E[i, k] * T_E_S[k, j]
                T_B_S[i, j] = acc
    r = wp.vec3d()
    for i in range(3):
        acc = zero
        for k in range(4):
            acc = acc + T_B_E[i, k] * T_E_A[k, 3]
        r[i] = acc - T_B_S[i, 3]
    f = wp.spatial_top(w_B)
    tau = wp.spatial_bottom(w_B) + wp.cross(r, f)
    out = wp.spatial_vectord()
    for j in range(3):
        acc_f = zero
        acc_t = zero
        for k in range(3):
            acc_f = acc_f + T_B_S[k, j] * f[k]
            acc_t = acc_t + T_B_S[k, j] * tau[k]
        out[j] = acc_f
        out[3 + j] = acc_t
    return out


@wp.kernel
def sensor_wrench_kernel(
    # Model:
    T_E_A: wp.mat44d,
    T_E_S: wp.mat44d,
    has_T_E_S: int,
    # Data in:
    w_B_in: wp.array(dtype=wp.spatial_vectord),
    T_B_E_in: wp.array(dtype=wp.mat44d),
    # Data out:
    w_S_out: wp.array(dtype=wp.spatial_vectord),
):
    """:func:`sensor_wrench` of each world."""
    i = wp.tid()
    w_S_out[i] = sensor_wrench(w_B_in[i], T_B_E_in[i], T_E_A, T_E_S, has_T_E_S)


def transform(pose6, dtype=F64, device="cpu") -> torch.Tensor:
    """``(4, 4)`` transform of ``[x, y, z, rx, ry, rz]`` (m, rotation vector in rad)."""
    p = torch.as_tensor(np.asarray(pose6, dtype=float), dtype=dtype, device=device)
    if p.shape != (6,) or not bool(torch.isfinite(p).all()):
        raise ValueError(f"a pose must be 6 finite values [x, y, z, rx, ry, rz] (m, rad), got {pose6!r}")
    return matrix_from_pose(torch.cat([p[:3], quat_from_rotvec(p[3:])])[None])[0]


@dataclass(frozen=True)
class CellConfig:
    """The robot cell of a skill controller.

    Attributes:
        robot: a shipped robot name or URDF path (``ur10e``: 500 Hz, ``ur10``: 125 Hz, ...).
        rate_hz: control rate (Hz); ``None`` = the robot's rate in :data:`CONTROL_RATES_HZ`.
        T_B_O: the passive part's true pose in the base, ``[x, y, z, rx, ry, rz]`` (m, rotation vector rad).
        T_E_A: the grasp, the active part's frame A in the flange frame E, same format.
        T_E_S: the wrist sensor frame S in E (``None`` = E).
        q_seed: joint configuration (rad) near which start configurations are solved (elbow up, tool down).
        servo: the joint position loops (2 substeps resolve a 20 Hz loop at 500 Hz).
        coupling: the series compliance robot structure + sensor + gripper (see :class:`CouplingConfig`).
        sensor: the wrist sensor model.
        substeps: simulator substeps per control period.
        held_damping: ``(d_lin, d_rot)`` (N s/m, N m s/rad) of the held part to the world: air and
            gripper losses, negligible next to the coupling's damper.
    """

    robot: str = "ur10e"
    rate_hz: float | None = None
    T_B_O: tuple = (0.55, 0.15, 0.25, 0.0, 0.0, 0.3)
    T_E_A: tuple = (0.01, -0.005, 0.10, math.pi, 0.0, 0.0)
    T_E_S: tuple | None = None
    q_seed: tuple = (0.3, -1.9, 2.1, -1.77, -1.5708, 0.0)
    servo: ServoConfig = field(default_factory=lambda: ServoConfig(substeps=2))
    coupling: CouplingConfig = field(default_factory=CouplingConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    substeps: int = 1
    held_damping: tuple = (0.1, 1.0e-4)

    def __post_init__(self):
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"CellConfig.rate_hz must be > 0 or None, got {self.rate_hz!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"CellConfig.substeps must be an int >= 1, got {self.substeps!r}")
        for name in ("T_B_O", "T_E_A") + (("T_E_S",) if self.T_E_S is not None else ()):
            transform(getattr(self, name))
        d = tuple(self.held_damping)
        if len(d) != 2 or not all(math.isfinite(v) and v > 0 for v in d):
            raise ValueError(f"CellConfig.held_damping must be 2 values > 0 (N s/m, N m s/rad), got {self.held_damping!r}")

    def control_rate(self, robot: Robot) -> float:
        if self.rate_hz is not None:
            return float(self.rate_hz)
        if robot.name not in CONTROL_RATES_HZ:
            raise ValueError(f"no default control rate for robot {robot.name!r}; set CellConfig.rate_hz")
        return CONTROL_RATES_HZ[robot.name]


@dataclass(frozen=True)
class Measurement:
    """What the controller sees each cycle.

    Attributes:
        q / q_dot: ``(B, n)`` joint encoders (rad, rad/s).
        f: ``(B, 6)`` wrist sensor reading, the wrench the flange exerts on the held tool, S axes about S.
        T_B_E: ``(B, 4, 4)`` flange pose from forward kinematics of ``q``.
        twist_E: ``(B, 6)`` flange twist ``J q_dot`` (base axes, at E).
    """

    q: torch.Tensor
    q_dot: torch.Tensor
    f: torch.Tensor
    T_B_E: torch.Tensor
    twist_E: torch.Tensor


class ArmHeldPlant:
    """``num_worlds`` arms of one kind holding ``task``'s active part in front of its passive part.

    Args:
        task: the assembly task (geometry, contact, the part's mass and inertia).
        cell: the robot cell.
        num_worlds: B.
        device: torch/Warp device.
        threads: CPU threads of the simulator (see :class:`~warp_assembly.sim.AssemblySim`); ``None``: one below
            256 worlds (a thread pool costs more than it saves there), else every core.
    """

    def __init__(self, task: AssemblyTask, cell: CellConfig, num_worlds: int, device: str = "cpu",
                 threads: int | None = None):
        self.task = task
        self.cell = cell
        self.num_worlds = int(num_worlds)
        self.device = torch.device(device)
        self.robot = load_robot(cell.robot, dtype=F64, device=self.device)
        if len(cell.q_seed) != self.robot.dof:
            raise ValueError(f"CellConfig.q_seed has {len(cell.q_seed)} joints but {self.robot.name} has {self.robot.dof}; "
                             f"give a seed configuration of the robot in use")
        self.rate_hz = cell.control_rate(self.robot)
        self.period = 1.0 / self.rate_hz
        kw = dict(dtype=F64, device=self.device)
        self.T_B_O = transform(cell.T_B_O, **kw)
        self.T_E_A = transform(cell.T_E_A, **kw)
        self.T_E_S = None if cell.T_E_S is None else transform(cell.T_E_S, **kw)
        self._T_O_B = invert(self.T_B_O)
        self._chain = ChainModel(self.robot, VirtualModel(1.0))
        params = replace(task.sim_params, frame_dt=self.period, substeps=cell.substeps,
                         d_lin=float(cell.held_damping[0]), d_rot=float(cell.held_damping[1]))
        if threads is None and self.num_worlds < 256:
            threads = 1
        # an arm holds its part pressed in contact for seconds at 500 Hz: the bounds skip most samples there
        self.sim = AssemblySim(task, self.num_worlds, params=params, device=str(device), threads=threads,
                               coupling=cell.coupling, nonfinite_input="flag", clearance_bounds=True)
        self.sensor = WristSensor(cell.sensor, self.num_worlds, self.period, device=self.device)
        vel = torch.as_tensor(self.robot.spec.velocity, **kw)
        self._vmax = torch.where(torch.isfinite(vel), vel, torch.full_like(vel, 10.0))
        self._wp_device = str(wp.get_device(str(device)))
        self._T_O_B_wp = wp.mat44d(*self._T_O_B.cpu().numpy().ravel())
        self._T_E_A_wp = wp.mat44d(*self.T_E_A.cpu().numpy().ravel())
        self._T_E_S_wp = wp.mat44d(*(np.eye(4) if self.T_E_S is None else self.T_E_S.cpu().numpy()).ravel())
        self._target_x = torch.zeros(self.num_worlds, 7, dtype=torch.float32, device=self.device)
        self._target_x_dot = torch.zeros(self.num_worlds, 6, dtype=torch.float32, device=self.device)
        self.servo: ServoState | None = None
        self._kin: tuple[torch.Tensor, torch.Tensor] | None = None
        self._no_wrench = torch.zeros(self.num_worlds, 6, dtype=torch.float32, device=self.device)
        self.time = 0.0

    # ------------------------------------------------------------------ set-up
    def start_configurations(self, starts: torch.Tensor, iterations: int = 60) -> torch.Tensor:
        """Joint positions ``(n, dof)`` that hold A at the poses ``starts`` ``(n, 7)`` (in O, true frame),
        solved by FDCC as an IK solver (motion tracking with many internal iterations, section 4.3.3).

        Raises:
            RuntimeError: a start is out of reach (residual above 1e-6 m / 1e-5 rad), naming the worlds.
        """
        n = starts.shape[0]
        kw = dict(dtype=F64, device=self.device)
        T_B_A = self.T_B_O @ matrix_from_pose(starts.to(**kw))
        T_B_E = T_B_A @ invert(self.T_E_A).expand(n, 4, 4)
        x_d = pose_from_matrix(T_B_E)
        q = torch.as_tensor(self.cell.q_seed, **kw).expand(n, self.robot.dof).clone()
        ik = FDCC(self.robot, motion_tracking(K=1.0, iterations=iterations, dt=1.0, gamma=100.0))
        zeros = torch.zeros(n, 6, **kw)
        state = ik.initial_state(q)
        for _ in range(4):
            out = ik.step(state, x_d, zeros, zeros, state.q, torch.zeros_like(q), zeros)
            state = out.state
        q = state.q
        T, _, _ = self._chain(q)
        err_p = (T[:, :3, 3] - T_B_E[:, :3, 3]).norm(dim=1)
        err_r = (T[:, :3, :3] - T_B_E[:, :3, :3]).flatten(1).norm(dim=1)
        bad = (err_p > 1e-6) | (err_r > 1e-5) | ~torch.isfinite(err_p)
        if bool(bad.any()):
            idx = bad.nonzero()[:, 0].tolist()[:8]
            raise RuntimeError(f"start poses out of reach of {self.robot.name} from q_seed {self.cell.q_seed}: worlds "
                               f"{idx}, position residuals {err_p[bad][:8].tolist()} m")
        return q

    def reset(self, starts: torch.Tensor) -> torch.Tensor:
        """Put every world's part at ``starts`` ``(B, 7)`` (A in O), the arm at rest holding it there,
        the coupling relaxed. Returns the start joint positions ``(B, dof)``."""
        if starts.shape != (self.num_worlds, 7):
            raise ValueError(f"starts must have shape ({self.num_worlds}, 7), got {tuple(starts.shape)}")
        q0 = self.start_configurations(starts)
        self.servo = servo_init(q0, self.cell.servo)
        self.time = 0.0
        self._update_kinematics()
        x, _ = self._target()
        self.sim.reset(x)
        self.sensor.reset(torch.ones(self.num_worlds, dtype=torch.bool, device=self.device),
                          torch.zeros(self.num_worlds, 6, dtype=F64, device=self.device))
        self._wrench = torch.zeros(self.num_worlds, 6, dtype=F64, device=self.device)
        return q0

    # ------------------------------------------------------------------ loop
    def measure(self) -> Measurement:
        """Encoders, wrist sensor and flange kinematics now."""
        T, twist = self._kin
        f_S = torch.empty(self.num_worlds, 6, dtype=F64, device=self.device)
        wp.launch(sensor_wrench_kernel, dim=self.num_worlds, device=self._wp_device,
                  inputs=[self._T_E_A_wp, self._T_E_S_wp, int(self.T_E_S is not None),
                          wp.from_torch(self._wrench, dtype=wp.spatial_vectord), wp.from_torch(T, dtype=wp.mat44d)],
                  outputs=[wp.from_torch(f_S, dtype=wp.spatial_vectord)])
        return Measurement(q=self.servo.q.clone(), q_dot=self.servo.q_dot.clone(), f=self.sensor.read(f_S),
                           T_B_E=T, twist_E=twist)

    def step(self, q_cmd: torch.Tensor) -> None:
        """Receive the joint command ``q_cmd`` ``(B, dof)`` (rad) and advance one control period."""
        self.servo_and_kinematics(q_cmd)
        self.simulate()

    def servo_and_kinematics(self, q_cmd: torch.Tensor) -> None:
        """First half of :meth:`step`: the servos move over one period; flange pose and twist follow."""
        self.robot.check_q(q_cmd, "q_cmd")
        self.servo = servo_step(self.servo, q_cmd, self.period, self.cell.servo, self.robot.lower, self.robot.upper,
                                self._vmax)
        self._update_kinematics()

    def simulate(self) -> None:
        """Second half of :meth:`step`: the held part follows the flange over the same period."""
        x, xd = self._target()
        self.sim.step(self._no_wrench, x, xd, export=False)
        # the coupling's wrench on the part (O axes, about A) is what the flange exerts on its tool
        R = self.T_B_O[:3, :3].expand(self.num_worlds, 3, 3)
        w = self.sim.coupling_wrench.to(F64)
        self._wrench = torch.cat([(R @ w[:, :3, None])[..., 0], (R @ w[:, 3:, None])[..., 0]], dim=1)
        self.time += self.period

    def part_state(self):
        """The held part's simulator state (true pose in O, contact, status), see :class:`SimState`."""
        return self.sim.state()

    def _update_kinematics(self) -> None:
        T, J, _ = self._chain(self.servo.q)
        self._kin = (T, (J @ self.servo.q_dot[..., None])[..., 0])

    def _target(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Where the flange puts A: pose ``(B, 7)`` and twist ``(B, 6)`` in the true O (float32)."""
        T, twist = self._kin
        wp.launch(held_target_kernel, dim=self.num_worlds, device=self._wp_device,
                  inputs=[self._T_O_B_wp, self._T_E_A_wp, wp.from_torch(T.contiguous(), dtype=wp.mat44d),
                          wp.from_torch(twist.contiguous(), dtype=wp.spatial_vectord)],
                  outputs=[wp.from_torch(self._target_x), wp.from_torch(self._target_x_dot)])
        return self._target_x, self._target_x_dot
