"""The skill controller's arm loop fused: every control cycle of a skill tick's hold in one Warp launch.

The step-by-step loop (``plant.measure()``, ``ctl.step(m)``, ``plant.step(q)``) costs a dozen torch ops and
Warp launches per control cycle, on tensors of a few numbers per arm. :class:`ArmLoop` runs the same cycles
with one thread per arm that loops over the cycles between two skill ticks, in the step-by-step path's order
and arithmetic, stage for stage:

1. the wrist sensor reads the coupling wrench of the last frame (:func:`~skill_controller.plant.sensor_wrench`,
   then :class:`~skill_controller.sensor.WristSensor`'s bias, noise and low-pass; the noise is drawn before the
   launch by the sensor's own generator, as many draws as cycles);
2. FDCC's cycle (:func:`fdcc_batched.control.fused_cycle.cycle_func`) turns it, the joint encoders and the held
   skill wrench into a joint command;
3. the servos move (:func:`fdcc_batched.plant.servo.servo_step`, op for op in :func:`servo_world`);
4. forward kinematics and ``J q_dot`` give the flange pose and twist (products summed as torch sums them);
5. the held part follows over the period (:func:`~skill_controller.plant.held_target`,
   ``warp_assembly.sim.kernels.import_target`` and ``frame_world``) and its coupling wrench is turned into base
   axes for the next reading.

The skill ticks in torch between launches (:meth:`SkillController.tick`), exactly where ``ctl.step`` would tick.
Outcomes equal the step-by-step path's bit for bit (``tests/test_skill_controller.py``). On the CPU the arms are
split into the simulator's chunks (:meth:`~warp_assembly.sim.AssemblySim.map_chunks`), one launch per thread and
hold; on CUDA it is one launch per hold.
"""

from __future__ import annotations

import functools
import math

import torch
import warp as wp

from fdcc_batched.control.controller import ControllerState
from fdcc_batched.control.fused_cycle import CycleParams, cycle_func
from fdcc_batched.plant.servo import ServoState
from fdcc_batched.virtual_model import VirtualModel, virtual_body_inertias
from fdcc_batched.warp_chain import ChainData, chain_data, chain_funcs
from warp_assembly.geometry.sdf import SdfShape
from warp_assembly.sim.coupling import CouplingParams
from warp_assembly.sim.kernels import cpu_flags_with_inlining, frame_world_func, import_target
from warp_assembly.sim.model import Samples, StepParams

from .controller import SkillController
from .plant import ArmHeldPlant, Measurement, held_target, sensor_wrench

f64 = wp.float64
F64 = torch.float64

# the held part's frame code is the bulk of the kernel: compile it as warp_assembly's kernels are (no adjoints,
# LLVM inlining raised; kernels.cpu_flags_with_inlining)
MODULE_OPTIONS = {"enable_backward": False,
                  "cpu_compiler_flags": cpu_flags_with_inlining(getattr(wp.config, "cpu_compiler_flags", None))}


@wp.struct
class ArmCell:
    """The cell's constants (:class:`~skill_controller.plant.ArmHeldPlant`): frames, servo loop, sensor model."""

    T_O_B: wp.mat44d  # true passive part, inverted
    T_E_A: wp.mat44d  # grasp
    T_E_S: wp.mat44d  # sensor frame (identity unless has_T_E_S)
    has_T_E_S: int
    R_B_O: wp.mat33d
    period: f64  # control period (s)
    servo_substeps: int
    servo_h: f64  # period / substeps
    servo_ww: f64  # omega², as servo_step forms it
    servo_zw: f64  # 2 zeta omega, likewise
    q_lower: wp.array(dtype=f64)  # the robot's joint limits (rad)
    q_upper: wp.array(dtype=f64)
    qd_max: wp.array(dtype=f64)  # servo velocity limits (rad/s)
    sensor_bias: wp.array(dtype=f64)  # (6,)
    sensor_sigma: wp.array(dtype=f64)  # (6,)
    sensor_alpha: f64
    sensor_noisy: int
    frame_dt: f64  # the held-part simulator's frame, one control period


@wp.struct
class ArmData:
    """Each arm's state (updated in place) and the last cycle's measurement; arrays ``(B, ...)``."""

    servo_q: wp.array2d(dtype=f64)
    servo_q_dot: wp.array2d(dtype=f64)
    servo_q_set: wp.array2d(dtype=f64)
    pending: wp.array3d(dtype=f64)  # (latency, B, n) commands in transit, oldest first
    sensor: wp.array2d(dtype=f64)  # the low-pass filter's state, the last reading
    noise: wp.array3d(dtype=f64)  # (cycles, B, 6) standard normal draws of this launch's readings
    T_B_E: wp.array(dtype=wp.mat44d)  # flange pose and twist after the last cycle
    twist_E: wp.array(dtype=wp.spatial_vectord)
    wrench: wp.array(dtype=wp.spatial_vectord)  # coupling wrench on the part (base axes, about A)
    meas_q: wp.array2d(dtype=f64)  # the last cycle's measurement: encoders and reading
    meas_q_dot: wp.array2d(dtype=f64)
    meas_f: wp.array2d(dtype=f64)
    rejected: wp.array(dtype=wp.int8)  # each arm's first non-zero FDCC status (0: none yet)
    target_x: wp.array2d(dtype=wp.float32)  # the coupling target (ArmHeldPlant._target's buffers)
    target_x_dot: wp.array2d(dtype=wp.float32)
    world_time: wp.array(dtype=f64)  # the simulator's per-world clock


@wp.func
def servo_world(cell: ArmCell, data: ArmData, q_cmd: wp.array2d(dtype=f64), b: int):
    """:func:`fdcc_batched.plant.servo.servo_step` for arm ``b`` (same operations in the same order)."""
    L = data.pending.shape[0]
    for i in range(data.servo_q.shape[1]):
        target = q_cmd[b, i]
        if L > 0:
            target = data.pending[0, b, i]
            for k in range(L - 1):
                data.pending[k, b, i] = data.pending[k + 1, b, i]
            data.pending[L - 1, b, i] = q_cmd[b, i]
        start = data.servo_q_set[b, i]
        slope = (target - start) / cell.period
        q = data.servo_q[b, i]
        qd = data.servo_q_dot[b, i]
        for s in range(cell.servo_substeps):
            q_set = start + slope * (cell.servo_h * f64(s + 1))
            qdd = cell.servo_ww * (q_set - q) + cell.servo_zw * (slope - qd)
            qd = wp.min(wp.max(qd + cell.servo_h * qdd, -cell.qd_max[i]), cell.qd_max[i])
            q_new = q + cell.servo_h * qd
            q = wp.min(wp.max(q_new, cell.q_lower[i]), cell.q_upper[i])
            if q != q_new:
                qd = f64(0.0)
        data.servo_q[b, i] = q
        data.servo_q_dot[b, i] = qd
        data.servo_q_set[b, i] = target


@wp.func
def wrench_to_base(R_B_O: wp.mat33d, w: wp.spatial_vector) -> wp.spatial_vectord:
    """The simulator's float32 coupling wrench (O axes) in base axes, in float64 summed from zero as
    ``ArmHeldPlant.simulate``'s torch product."""
    out = wp.spatial_vectord()
    for i in range(3):
        acc_f = f64(0.0)
        acc_t = f64(0.0)
        for k in range(3):
            acc_f = acc_f + R_B_O[i, k] * f64(w[k])
            acc_t = acc_t + R_B_O[i, k] * f64(w[3 + k])
        out[i] = acc_f
        out[3 + i] = acc_t
    return out


@functools.cache
def _kernel(n: int, clearance_bounds: bool):
    """The arm-loop kernel for ``n``-joint arms, the held part's frame with or without clearance bounds."""
    c = chain_funcs(n)
    fdcc_cycle = cycle_func(n)
    frame_world = frame_world_func(clearance_bounds)
    Vn = c.Vn

    def arm_loop(
        fk_chain: ChainData,
        # FDCC: FDCC.cycle_arguments() ...
        chain: ChainData,
        prm: CycleParams,
        lower: wp.array(dtype=f64),
        upper: wp.array(dtype=f64),
        lo: wp.array(dtype=f64),
        hi: wp.array(dtype=f64),
        K: wp.array2d(dtype=f64),
        D: wp.array2d(dtype=f64),
        K_P: wp.array2d(dtype=f64),
        K_D: wp.array2d(dtype=f64),
        # ... its targets, its state (updated in place), its pose output (unused) and status
        x_d: wp.array2d(dtype=f64),
        x_dot_d: wp.array2d(dtype=f64),
        f_d: wp.array2d(dtype=f64),
        ctl_q: wp.array2d(dtype=f64),
        ctl_q_dot: wp.array2d(dtype=f64),
        ctl_f_n: wp.array2d(dtype=f64),
        ctl_x: wp.array2d(dtype=f64),
        ctl_status: wp.array(dtype=wp.int8),
        cell: ArmCell,
        data: ArmData,
        # the held part: AssemblySim.frame_arguments()
        passive: SdfShape,
        active: SdfShape,
        active_samples: Samples,
        passive_samples: Samples,
        step: StepParams,
        coupling: CouplingParams,
        f_h: wp.array(dtype=wp.spatial_vector),
        target_q: wp.array(dtype=wp.transform),
        target_qd: wp.array(dtype=wp.spatial_vector),
        body_q: wp.array(dtype=wp.transform),
        body_qd: wp.array(dtype=wp.spatial_vector),
        status: wp.array(dtype=wp.int32),
        contact_wrench: wp.array(dtype=wp.spatial_vector),
        max_depth: wp.array(dtype=wp.float32),
        contact_count: wp.array(dtype=wp.int32),
        cache_pose: wp.array(dtype=wp.transform),
        cache_valid: wp.array(dtype=wp.int32),
        active_masks: wp.array2d(dtype=wp.int32),
        passive_masks: wp.array2d(dtype=wp.int32),
        coupling_wrench: wp.array(dtype=wp.spatial_vector),
        anchor_s: wp.array2d(dtype=wp.vec3),
        anchor_stamp: wp.array2d(dtype=wp.int32),
        clock: wp.array(dtype=wp.int32),
        clearance: wp.array2d(dtype=wp.float32),
        cluster_clearance: wp.array2d(dtype=wp.float32),
        bound_pose: wp.array(dtype=wp.transform),
        odometer: wp.array2d(dtype=wp.float64),
        cycles: int,
        world_offset: int,
    ):
        b = wp.tid() + world_offset
        T = data.T_B_E[b]
        tw = data.twist_E[b]
        w_B = data.wrench[b]
        for cyc in range(cycles):
            # 1. the measurement (ArmHeldPlant.measure, WristSensor.read)
            f_S = sensor_wrench(w_B, T, cell.T_E_A, cell.T_E_S, cell.has_T_E_S)
            for k in range(6):
                raw = f_S[k] + cell.sensor_bias[k]
                if cell.sensor_noisy != 0:
                    raw = raw + data.noise[cyc, b, k] * cell.sensor_sigma[k]
                s = data.sensor[b, k]
                s = s + cell.sensor_alpha * (raw - s)
                data.sensor[b, k] = s
                data.meas_f[b, k] = s
            for i in range(wp.static(n)):
                data.meas_q[b, i] = data.servo_q[b, i]
                data.meas_q_dot[b, i] = data.servo_q_dot[b, i]
            # 2. FDCC (SkillWrenchFDCC.step): its new state q is the command
            fdcc_cycle(chain, prm, lower, upper, lo, hi, K, D, K_P, K_D, ctl_q, ctl_q_dot, ctl_f_n, x_d, x_dot_d, f_d,
                       data.meas_q, data.meas_q_dot, data.meas_f, ctl_q, ctl_q_dot, ctl_f_n, ctl_x, ctl_status, b)
            if data.rejected[b] == wp.int8(0):
                data.rejected[b] = ctl_status[b]
            # 3. the servos (ArmHeldPlant.servo_and_kinematics)
            servo_world(cell, data, ctl_q, b)
            # 4. flange pose and twist J q_dot, the product summed from zero as torch's
            qv = Vn()
            for i in range(wp.static(n)):
                qv[i] = data.servo_q[b, i]
            R_E, p_E, Z, V, Hb, Ibar = c.forward(qv, fk_chain)
            J = c.jacobian(Z, V, p_E)
            for k in range(6):
                acc = f64(0.0)
                for i in range(wp.static(n)):
                    acc = acc + J[k, i] * data.servo_q_dot[b, i]
                tw[k] = acc
            T = wp.mat44d(R_E[0, 0], R_E[0, 1], R_E[0, 2], p_E[0], R_E[1, 0], R_E[1, 1], R_E[1, 2], p_E[1],
                          R_E[2, 0], R_E[2, 1], R_E[2, 2], p_E[2], f64(0.0), f64(0.0), f64(0.0), f64(1.0))
            # 5. the held part over the period (ArmHeldPlant.simulate, AssemblySim.step)
            held_target(cell.T_O_B, cell.T_E_A, T, tw, data.target_x, data.target_x_dot, b)
            import_target(data.target_x, data.target_x_dot, target_q, target_qd, status, b)
            frame_world(passive, active, active_samples, passive_samples, step, coupling, f_h, target_q, target_qd,
                        body_q, body_qd, status, contact_wrench, max_depth, contact_count, cache_pose, cache_valid,
                        active_masks, passive_masks, coupling_wrench, anchor_s, anchor_stamp, clock, clearance,
                        cluster_clearance, bound_pose, odometer, b)
            w_B = wrench_to_base(cell.R_B_O, coupling_wrench[b])
            data.world_time[b] = data.world_time[b] + cell.frame_dt
        data.T_B_E[b] = T
        data.twist_E[b] = tw
        data.wrench[b] = w_B

    key = f"skill_controller_arm_loop_n{n}_b{int(clearance_bounds)}"
    module = wp.get_module(f"skill_controller.arm_loop.{key}")  # one per variant: another compiles alone
    wp.set_module_options(MODULE_OPTIONS, module=module)
    return wp.Kernel(arm_loop, key=key, module=module)


def _wp(t: torch.Tensor, dtype=None) -> wp.array:
    return wp.from_torch(t, dtype=dtype)


class ArmLoop:
    """Runs ``plant`` under ``ctl`` a number of control cycles at a time (module docstring).

    Args:
        plant: the arms holding their parts.
        ctl: the skill controller driving ``plant`` (FDCC fused: a float64 robot, mapping ``fd`` or ``jt``).

    The loop and the step-by-step methods share their state: :meth:`run` starts from the plant's and the
    controller's current state and leaves it there, so the two can alternate. Between runs the state tensors
    (``plant.servo``, the controller's FDCC state, the sensor) are this loop's buffers, updated in place.
    :attr:`rejected` ``(B,)`` int8 holds each arm's first non-zero FDCC status since the loop was made.
    """

    def __init__(self, plant: ArmHeldPlant, ctl: SkillController):
        if ctl.plant is not plant:
            raise ValueError("ctl must be the skill controller of this plant (SkillController(model, task, plant))")
        fdcc = ctl.wrench.fdcc
        if not fdcc.fused:
            raise ValueError(f"the arm loop runs FDCC's fused cycle, which needs a float64 robot and mapping 'fd' or "
                             f"'jt'; got {plant.robot.dtype} and {fdcc.config.mapping!r}")
        if plant.servo is None or ctl.wrench.state is None:
            raise ValueError("reset the plant and the controller before making their arm loop "
                             "(ctl.reset(plant.reset(starts)))")
        self.plant, self.ctl = plant, ctl
        B, n = plant.num_worlds, plant.robot.dof
        L = plant.cell.servo.latency_cycles
        kw = dict(dtype=F64, device=plant.device)
        self._servo = ServoState(q=torch.zeros(B, n, **kw), q_dot=torch.zeros(B, n, **kw),
                                 q_set=torch.zeros(B, n, **kw), pending=torch.zeros(L, B, n, **kw))
        self._sensor = torch.zeros(B, 6, **kw)
        # a launch never crosses a tick, so it reads at most a hold's samples
        self._noise = torch.zeros(ctl.tick_cycles if plant.sensor.noisy else 0, B, 6, **kw)
        self._T = torch.zeros(B, 4, 4, **kw)
        self._twist = torch.zeros(B, 6, **kw)
        self._wrench = torch.zeros(B, 6, **kw)
        self._meas_q, self._meas_q_dot, self._meas_f = (torch.zeros(B, n, **kw), torch.zeros(B, n, **kw),
                                                        torch.zeros(B, 6, **kw))
        self.rejected = torch.zeros(B, dtype=torch.int8, device=plant.device)
        self._ctl = ControllerState(q=torch.zeros(B, n, **kw), q_dot=torch.zeros(B, n, **kw),
                                    f_n=torch.zeros(B, 6, **kw),
                                    status=torch.zeros(B, dtype=torch.int8, device=plant.device))
        self._f_d = torch.zeros(B, 6, **kw)
        self._ctl_x = torch.zeros(B, 7, **kw)

        cell = ArmCell()
        cell.T_O_B, cell.T_E_A, cell.T_E_S = plant._T_O_B_wp, plant._T_E_A_wp, plant._T_E_S_wp
        cell.has_T_E_S = int(plant.T_E_S is not None)
        cell.R_B_O = wp.mat33d(*plant.T_B_O[:3, :3].cpu().numpy().ravel())
        sc = plant.cell.servo
        w = 2.0 * math.pi * sc.bandwidth_hz
        cell.period = plant.period
        cell.servo_substeps = sc.substeps
        cell.servo_h = plant.period / sc.substeps
        cell.servo_ww = w * w
        cell.servo_zw = 2.0 * sc.damping_ratio * w
        cell.q_lower, cell.q_upper = _wp(plant.robot.lower, f64), _wp(plant.robot.upper, f64)
        cell.qd_max = _wp(plant._vmax, f64)
        sensor = plant.sensor
        cell.sensor_bias, cell.sensor_sigma = _wp(sensor.bias, f64), _wp(sensor.sigma, f64)
        cell.sensor_alpha = sensor.alpha
        cell.sensor_noisy = int(sensor.noisy)
        cell.frame_dt = plant.sim.params.frame_dt
        data = ArmData()
        sv = self._servo
        data.servo_q, data.servo_q_dot, data.servo_q_set = _wp(sv.q, f64), _wp(sv.q_dot, f64), _wp(sv.q_set, f64)
        data.pending = _wp(sv.pending, f64)
        data.sensor, data.noise = _wp(self._sensor, f64), _wp(self._noise, f64)
        data.T_B_E, data.twist_E = _wp(self._T, wp.mat44d), _wp(self._twist, wp.spatial_vectord)
        data.wrench = _wp(self._wrench, wp.spatial_vectord)
        data.meas_q, data.meas_q_dot, data.meas_f = (_wp(t, f64) for t in (self._meas_q, self._meas_q_dot,
                                                                              self._meas_f))
        data.rejected = _wp(self.rejected, wp.int8)
        data.target_x, data.target_x_dot = _wp(plant._target_x), _wp(plant._target_x_dot)
        data.world_time = _wp(plant.sim.world_time, f64)
        # forward kinematics and the Jacobian read the chain's geometry only; its inertias go unused
        fk_chain = chain_data(plant.robot, virtual_body_inertias(plant.robot.spec, VirtualModel(1.0)),
                              plant._wp_device)
        wrench = ctl.wrench
        sim_in, sim_out = plant.sim.frame_arguments(_wp(plant._no_wrench, wp.spatial_vector))
        st = self._ctl
        # kept: a recorded launch holds raw pointers, and the chain's arrays live only as long as their struct
        self._args = [fk_chain, *fdcc.cycle_arguments(), _wp(wrench._x_d, f64), _wp(wrench._zeros, f64),
                      _wp(self._f_d, f64), _wp(st.q, f64), _wp(st.q_dot, f64), _wp(st.f_n, f64), _wp(self._ctl_x, f64),
                      _wp(st.status, wp.int8), cell, data, *sim_in, *sim_out]
        kernel = _kernel(n, plant.sim.clearance_bounds)
        self._launches = {offset: wp.launch(kernel, dim=count, device=plant._wp_device,
                                            inputs=[*self._args, 0, offset], record_cmd=True)
                          for offset, count in plant.sim.chunks}

    def run(self, cycles: int) -> None:
        """Advance ``cycles`` control cycles, as many rounds of ``plant.step(ctl.step(plant.measure()))`` would
        (bit for bit), the skill ticking where ``ctl.step`` would tick."""
        if not (isinstance(cycles, int) and cycles >= 0):
            raise ValueError(f"cycles must be an int >= 0, got {cycles!r}")
        ctl = self.ctl
        self._adopt()
        self._f_d.copy_(ctl.wrench.target(ctl.f_h))  # the held wrench, also after step-by-step cycles
        while cycles > 0:
            phase = ctl.cycle % ctl.tick_cycles
            if phase == 0:
                ctl.tick(self._T, self._twist)
                self._f_d.copy_(ctl.wrench.target(ctl.f_h))
            n = min(cycles, ctl.tick_cycles - phase)
            self._launch(n)
            ctl.cycle += n
            cycles -= n
        self._publish()

    def measurement(self) -> Measurement:
        """The last cycle's measurement: encoders and sensor reading at its start (what ``plant.measure()``
        returned then) and the flange kinematics after it (what it would return now); copies."""
        return Measurement(q=self._meas_q.clone(), q_dot=self._meas_q_dot.clone(), f=self._meas_f.clone(),
                           T_B_E=self._T.clone(), twist_E=self._twist.clone())

    def _launch(self, n: int) -> None:
        plant, sim = self.plant, self.plant.sim
        if plant.sensor.noisy:
            plant.sensor.draw_noise(self._noise[:n])
        for cmd in self._launches.values():
            cmd.set_param_at_index(len(self._args), n)
        # on CUDA in torch's stream, after the noise and the tick's wrench (one chunk there)
        stream = None if plant.device.type == "cpu" else wp.stream_from_torch(plant.device)
        sim.map_chunks(lambda offset, count: self._launches[offset].launch(stream))
        # the clocks add one period per cycle, as the step-by-step path does (a product would round otherwise)
        for _ in range(n):
            plant.time += plant.period
            sim.time += sim.params.frame_dt

    def _pairs(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """(the plant's and controller's current state tensor, this loop's buffer for it)."""
        p, s, w, c = self.plant, self.plant.servo, self.ctl.wrench.state, self._ctl
        return [(s.q, self._servo.q), (s.q_dot, self._servo.q_dot), (s.q_set, self._servo.q_set),
                (s.pending, self._servo.pending), (p.sensor.state, self._sensor), (p._kin[0], self._T),
                (p._kin[1], self._twist), (p._wrench, self._wrench), (w.q, c.q), (w.q_dot, c.q_dot), (w.f_n, c.f_n),
                (w.status, c.status)]

    def _adopt(self) -> None:
        # after a run the state tensors are the buffers; a step-by-step cycle replaces them with new tensors
        for current, buffer in self._pairs():
            if current is not buffer:
                buffer.copy_(current)

    def _publish(self) -> None:
        p, w = self.plant, self.ctl.wrench
        p.servo = self._servo
        p.sensor.state = self._sensor
        p._kin = (self._T, self._twist)
        p._wrench = self._wrench
        w.state = self._ctl
