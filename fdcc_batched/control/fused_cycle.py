"""The whole FDCC control cycle (Algorithm 1) as one Warp kernel, one thread per robot, float64.

Per robot and cycle the thread checks the inputs (the :class:`~fdcc_batched.control.validate.Status` codes),
then runs the internal iterations entirely in registers: FK, Jacobian and virtual inertia ``H`` (the functions
of :mod:`fdcc_batched.warp_chain`), the axis-angle pose error (steps 4-6), the net force
``f_n = f^d - f + K dx + D dx_dot`` (eq. 4.1, or its specialisations 4.9 / 4.10), the PD law
``f_c = K_P f_n + K_D f_n_dot`` (eq. 4.8), ``q_ddot = H^-1 J^T f_c`` (eq. 4.3) by Cholesky (or ``J^T f_c``),
null-space damping for redundant arms, the integration of Table 4.2 / 4.3 (or cartesian_controllers' forward
Euler with velocity decay) and the joint-limit clamp, with the options of
:class:`~fdcc_batched.control.config.ControllerConfig` for cartesian_controllers' choices (pose-error clamp,
stiffness in the controlled frame, synchronized feedback, link-mass virtual model through ``ChainData``). It
computes exactly what the torch reference path of :class:`~fdcc_batched.control.controller.FDCC` computes
(tested to 1e-9); the torch glue of that path cost 2.6 µs per robot and cycle, this kernel a fraction of that.

Warp runs a CPU launch on one thread. Splitting the batch into two launches from two Python threads (ctypes
releases the GIL during a launch, checked) gave no gain on the shared 2-core machine (0.770 vs 0.779 µs per
robot at B = 4096, load average ~5), so the cycle is one launch.
"""


import functools
import numpy as np
import torch
import warp as wp

from ..robot import Robot
from ..virtual_model import virtual_body_inertias
from .config import FEEDBACKS, INTEGRATIONS, NET_FORCES, ControllerConfig
from .validate import Status
from ..warp_chain import ChainData, chain_data, chain_funcs

f64 = wp.float64
FUSED_MAPPINGS = ("fd", "jt")


@wp.struct
class CycleParams:
    """Run-time parameters of one control cycle (see :class:`~fdcc_batched.control.config.ControllerConfig`)."""

    dt: f64
    iterations: int
    integration: int  # index into INTEGRATIONS: 0 Table 4.2, 1 Table 4.3, 2 forward Euler (cartesian_controllers)
    velocity_decay: f64
    net_force: int  # index into NET_FORCES: 0 full (4.1), 1 motion (4.9), 2 force (4.10)
    feedback: int  # index into FEEDBACKS: 0 measured, 1 virtual, 2 synchronized
    max_position_error: f64  # inf: no clamp
    max_rotation_error: f64
    stiffness_in_C: int  # 1: K and D diagonal in C's axes, 0: in base axes
    keep_limit_velocity: int  # 1: a joint at a limit keeps its velocity, 0: it is dropped
    fd: int  # 1: q_ddot = H^-1 J^T f_c, 0: J^T f_c
    nullspace_damping: f64
    q_tolerance: f64
    max_force: f64
    max_torque: f64
    R_EC: wp.mat33d
    p_EC: wp.vec3d
    R_ES: wp.mat33d
    p_ES: wp.vec3d


@wp.func
def quat_from_matrix(m: wp.mat33d):
    """Scalar-first quaternion ``(w, x, y, z)`` of a rotation matrix, pytorch-kinematics' best-candidate method."""
    zero = f64(0.0)
    one = f64(1.0)
    a0 = wp.sqrt(wp.max(one + m[0, 0] + m[1, 1] + m[2, 2], zero))
    a1 = wp.sqrt(wp.max(one + m[0, 0] - m[1, 1] - m[2, 2], zero))
    a2 = wp.sqrt(wp.max(one - m[0, 0] + m[1, 1] - m[2, 2], zero))
    a3 = wp.sqrt(wp.max(one - m[0, 0] - m[1, 1] + m[2, 2], zero))
    flr = f64(0.1)
    out = wp.vec4d(a0 * a0, m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]) / (f64(2.0) * wp.max(a0, flr))
    best = a0
    if a1 > best:
        best = a1
        out = wp.vec4d(m[2, 1] - m[1, 2], a1 * a1, m[1, 0] + m[0, 1], m[0, 2] + m[2, 0]) / (f64(2.0) * wp.max(a1, flr))
    if a2 > best:
        best = a2
        out = wp.vec4d(m[0, 2] - m[2, 0], m[1, 0] + m[0, 1], a2 * a2, m[1, 2] + m[2, 1]) / (f64(2.0) * wp.max(a2, flr))
    if a3 > best:
        out = wp.vec4d(m[1, 0] - m[0, 1], m[2, 0] + m[0, 2], m[2, 1] + m[1, 2], a3 * a3) / (f64(2.0) * wp.max(a3, flr))
    return out


@wp.func
def quat_log(qt: wp.vec4d):
    """Rotation vector (axis times angle, rad) of a scalar-first quaternion, ``|r| <= pi``."""
    if qt[0] < f64(0.0):
        qt = -qt
    v = wp.vec3d(qt[1], qt[2], qt[3])
    s = wp.length(v)
    scale = f64(2.0) / qt[0]
    if not (s < f64(1.0e-8)):
        scale = f64(2.0) * wp.atan2(s, qt[0]) / s
    return v * scale


@wp.func
def pose_error(x_d: wp.array2d(dtype=f64), b: int, R: wp.mat33d, p: wp.vec3d):
    """``x^d - x``: position difference and the axis-angle of ``R^d R^-1`` (base frame), as two 3-vectors."""
    qc = quat_from_matrix(R)
    aw = x_d[b, 3]
    av = wp.vec3d(x_d[b, 4], x_d[b, 5], x_d[b, 6])
    bw = qc[0]
    bv = -wp.vec3d(qc[1], qc[2], qc[3])
    dw = aw * bw - wp.dot(av, bv)
    dv = aw * bv + bw * av + wp.cross(av, bv)
    dp = wp.vec3d(x_d[b, 0], x_d[b, 1], x_d[b, 2]) - p
    return dp, quat_log(wp.vec4d(dw, dv[0], dv[1], dv[2]))


@wp.func
def clamp_norm(v: wp.vec3d, bound: f64):
    """``v`` scaled down to the norm ``bound`` if longer (``bound = inf``: unchanged)."""
    n = wp.length(v)
    if n > bound:
        return v * (bound / n)
    return v


@wp.func
def diagonal_in(k: wp.vec3d, v: wp.vec3d, R: wp.mat33d, rotate: int):
    """``diag(k) v`` with ``diag(k)`` in base axes (``rotate = 0``) or in the axes of ``R`` (``R diag(k) R^T v``)."""
    if rotate == 1:
        return R * wp.cw_mul(k, wp.transpose(R) * v)
    return wp.cw_mul(k, v)


@wp.func
def write_pose(x: wp.array2d(dtype=f64), b: int, R: wp.mat33d, p: wp.vec3d):
    """``x[b] = [p, qw, qx, qy, qz]`` with ``qw >= 0``."""
    qt = quat_from_matrix(R)
    if qt[0] < f64(0.0):
        qt = -qt
    for k in range(3):
        x[b, k] = p[k]
    for k in range(4):
        x[b, 3 + k] = qt[k]


@wp.func
def input_status(x_d: wp.array2d(dtype=f64), x_dot_d: wp.array2d(dtype=f64), f_d: wp.array2d(dtype=f64),
                 q: wp.array2d(dtype=f64), q_dot: wp.array2d(dtype=f64), f: wp.array2d(dtype=f64),
                 lower: wp.array(dtype=f64), upper: wp.array(dtype=f64), prm: CycleParams, b: int):
    """The robot's :class:`Status` code; precedence NONFINITE > BAD_QUATERNION > Q_OUT_OF_RANGE > WRENCH."""
    finite = int(1)
    for k in range(7):
        if not wp.isfinite(x_d[b, k]):
            finite = 0
    for k in range(6):
        if not (wp.isfinite(x_dot_d[b, k]) and wp.isfinite(f_d[b, k]) and wp.isfinite(f[b, k])):
            finite = 0
    q_bad = int(0)
    for i in range(q.shape[1]):
        if not (wp.isfinite(q[b, i]) and wp.isfinite(q_dot[b, i])):
            finite = 0
        if q[b, i] < lower[i] - prm.q_tolerance or q[b, i] > upper[i] + prm.q_tolerance:
            q_bad = 1
    code = int(0)
    fl = wp.vec3d(f[b, 0], f[b, 1], f[b, 2])
    fa = wp.vec3d(f[b, 3], f[b, 4], f[b, 5])
    dl = wp.vec3d(f_d[b, 0], f_d[b, 1], f_d[b, 2])
    da = wp.vec3d(f_d[b, 3], f_d[b, 4], f_d[b, 5])
    if (wp.length(fl) > prm.max_force or wp.length(fa) > prm.max_torque or wp.length(dl) > prm.max_force
            or wp.length(da) > prm.max_torque):
        code = wp.static(int(Status.WRENCH_OUT_OF_RANGE))
    if q_bad == 1:
        code = wp.static(int(Status.Q_OUT_OF_RANGE))
    qn = wp.length(wp.vec4d(x_d[b, 3], x_d[b, 4], x_d[b, 5], x_d[b, 6]))
    if wp.abs(qn - f64(1.0)) > f64(1.0e-3):
        code = wp.static(int(Status.BAD_QUATERNION))
    if finite == 0:
        code = wp.static(int(Status.NONFINITE_INPUT))
    return code


@functools.cache
def cycle_func(n: int):
    """The control cycle of robot ``b`` for ``n`` joints as a Warp function: the kernel's body, with ``b`` its last
    argument, so that a caller's kernel can run it inside a longer per-robot loop (the skill controller's fused
    arm loop, ``skill_controller/arm_loop.py``). Outputs may alias their state inputs (``q_out`` ``state_q``,
    ``q_dot_out`` ``state_q_dot``, ``f_n_out`` ``state_f_n``): a state is read before its output is written."""
    c = chain_funcs(n)
    c6 = chain_funcs(6)
    Vn = c.Vn
    redundant = n > 6

    def fdcc_cycle(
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
        state_q: wp.array2d(dtype=f64),
        state_q_dot: wp.array2d(dtype=f64),
        state_f_n: wp.array2d(dtype=f64),
        x_d: wp.array2d(dtype=f64),
        x_dot_d: wp.array2d(dtype=f64),
        f_d: wp.array2d(dtype=f64),
        q: wp.array2d(dtype=f64),
        q_dot: wp.array2d(dtype=f64),
        f: wp.array2d(dtype=f64),
        q_out: wp.array2d(dtype=f64),
        q_dot_out: wp.array2d(dtype=f64),
        f_n_out: wp.array2d(dtype=f64),
        x_out: wp.array2d(dtype=f64),
        status_out: wp.array(dtype=wp.int8),
        b: int,
    ):
        zero = f64(0.0)
        code = input_status(x_d, x_dot_d, f_d, q, q_dot, f, lower, upper, prm, b)
        # each gain is (B, 6) per robot or (1, 6) shared
        gK = wp.min(b, K.shape[0] - 1)
        gD = wp.min(b, D.shape[0] - 1)
        gP = wp.min(b, K_P.shape[0] - 1)
        gV = wp.min(b, K_D.shape[0] - 1)
        qi = Vn()
        qdi = Vn()
        q_last = Vn()
        for i in range(wp.static(n)):
            q_last[i] = state_q[b, i]
            qi[i] = state_q[b, i]
            if code == 0 and prm.feedback != 1:  # measured or synchronized: start from the measured q
                qi[i] = q[b, i]
            if code == 0:
                if prm.feedback == 0:
                    qdi[i] = q_dot[b, i]
                else:
                    qdi[i] = state_q_dot[b, i]
            qi[i] = wp.min(wp.max(qi[i], lo[i]), hi[i])
        # synchronized (cartesian_controllers): the first pose error is taken at the last command
        R_last = wp.identity(n=3, dtype=f64)
        p_last = wp.vec3d()
        if code == 0 and prm.feedback == 2:
            R_El, p_El, Zl, Vl, Hbl, Ibl = c.forward(q_last, chain)
            R_last = R_El * prm.R_EC
            p_last = p_El + R_El * prm.p_EC
        f_prev = wp.spatial_vectord()
        for k in range(6):
            f_prev[k] = state_f_n[b, k]
        fs_l = wp.vec3d(f[b, 0], f[b, 1], f[b, 2])
        fs_a = wp.vec3d(f[b, 3], f[b, 4], f[b, 5])
        iterations = prm.iterations
        if code != 0:
            iterations = 1  # only the pose at the start configuration is reported
        for it in range(iterations):
            R_E, p_E, Z, V, Hb, Ibar = c.forward(qi, chain)
            R_C = R_E * prm.R_EC
            p_C = p_E + R_E * prm.p_EC
            if it == 0:
                write_pose(x_out, b, R_C, p_C)
            if code != 0:
                break
            J = c.jacobian(Z, V, p_C)
            x_dot = J * qdi
            # the sensor wrench (in S about S) in base axes about C
            R_S = R_E * prm.R_ES
            f_l = R_S * fs_l
            f_a = R_S * fs_a + wp.cross(p_E + R_E * prm.p_ES - p_C, f_l)
            f_n = wp.spatial_vectord()
            Dl = wp.vec3d(D[gD, 0], D[gD, 1], D[gD, 2])
            Da = wp.vec3d(D[gD, 3], D[gD, 4], D[gD, 5])
            if prm.net_force == 2:
                dv_l = diagonal_in(Dl, wp.vec3d(x_dot[0], x_dot[1], x_dot[2]), R_C, prm.stiffness_in_C)
                dv_a = diagonal_in(Da, wp.vec3d(x_dot[3], x_dot[4], x_dot[5]), R_C, prm.stiffness_in_C)
                for k in range(3):
                    f_n[k] = f_d[b, k] - f_l[k] - dv_l[k]
                    f_n[3 + k] = f_d[b, 3 + k] - f_a[k] - dv_a[k]
            else:
                R_X = R_C
                p_X = p_C
                if it == 0 and prm.feedback == 2:
                    R_X = R_last
                    p_X = p_last
                dp, dr = pose_error(x_d, b, R_X, p_X)
                dp = clamp_norm(dp, prm.max_position_error)
                dr = clamp_norm(dr, prm.max_rotation_error)
                k_l = diagonal_in(wp.vec3d(K[gK, 0], K[gK, 1], K[gK, 2]), dp, R_C, prm.stiffness_in_C)
                k_a = diagonal_in(wp.vec3d(K[gK, 3], K[gK, 4], K[gK, 5]), dr, R_C, prm.stiffness_in_C)
                for k in range(3):
                    f_n[k] = k_l[k]
                    f_n[3 + k] = k_a[k]
                if prm.net_force == 0:
                    dv_l = diagonal_in(Dl, wp.vec3d(x_dot_d[b, 0] - x_dot[0], x_dot_d[b, 1] - x_dot[1],
                                                    x_dot_d[b, 2] - x_dot[2]), R_C, prm.stiffness_in_C)
                    dv_a = diagonal_in(Da, wp.vec3d(x_dot_d[b, 3] - x_dot[3], x_dot_d[b, 4] - x_dot[4],
                                                    x_dot_d[b, 5] - x_dot[5]), R_C, prm.stiffness_in_C)
                    for k in range(3):
                        f_n[k] = f_n[k] + f_d[b, k] - f_l[k] + dv_l[k]
                        f_n[3 + k] = f_n[3 + k] + f_d[b, 3 + k] - f_a[k] + dv_a[k]
            f_c = wp.spatial_vectord()
            for k in range(6):
                f_c[k] = K_P[gP, k] * f_n[k] + K_D[gV, k] * (f_n[k] - f_prev[k]) / prm.dt
            q_ddot = wp.transpose(J) * f_c  # eq. 4.3 with H = I (JT) ...
            if prm.fd == 1:
                H = c.crba(Z, V, Hb, Ibar, chain)
                C, ok = c.cholesky(H)
                if ok == 0:
                    code = wp.static(int(Status.NUMERICAL_FAILURE))
                q_ddot = c.cholesky_solve(C, q_ddot)  # ... or H^-1 J^T f_c
            if wp.static(redundant):
                if prm.nullspace_damping > zero:
                    # (I - J^+ J) q_dot with J^+ = J^T (J J^T)^-1 for a full-row-rank J
                    C6, ok6 = c6.cholesky(J * wp.transpose(J))
                    if ok6 == 0:
                        code = wp.static(int(Status.NUMERICAL_FAILURE))
                    proj = qdi - wp.transpose(J) * c6.cholesky_solve(C6, x_dot)
                    q_ddot = q_ddot - prm.nullspace_damping * proj
            qd_prev = qdi
            if prm.integration == 0:
                qdi = Vn()
            qdi = prm.velocity_decay * (qdi + q_ddot * prm.dt)
            # semi-implicit schemes move by the new velocity, forward Euler (cartesian_controllers) by the previous
            q_step = qdi
            if prm.integration == 2:
                q_step = qd_prev
            for i in range(wp.static(n)):
                q_new = qi[i] + q_step[i] * prm.dt
                q_lim = wp.min(wp.max(q_new, lo[i]), hi[i])
                # at a limit the velocity into it is dropped (unless kept); the tangential joints keep theirs
                if q_lim != q_new and prm.keep_limit_velocity == 0:
                    qdi[i] = zero
                qi[i] = q_lim
            f_prev = f_n
        for i in range(wp.static(n)):
            if not (wp.isfinite(qi[i]) and wp.isfinite(qdi[i])):
                code = wp.static(int(Status.NUMERICAL_FAILURE))
        for i in range(wp.static(n)):
            q_out[b, i] = state_q[b, i]
            q_dot_out[b, i] = zero
            if code == 0:
                q_out[b, i] = qi[i]
                q_dot_out[b, i] = qdi[i]
        for k in range(6):
            f_n_out[b, k] = state_f_n[b, k]
            if code == 0:
                f_n_out[b, k] = f_prev[k]
        status_out[b] = wp.int8(code)

    return wp.func(fdcc_cycle, name=f"fdcc_control_cycle_func_n{n}", module=f"fdcc_batched.control.fused_cycle_n{n}")


@functools.cache
def _kernel(n: int):
    """The control-cycle kernel for ``n`` joints: :func:`cycle_func` for robot ``wp.tid()``."""
    cycle = cycle_func(n)

    def fdcc_cycle(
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
        state_q: wp.array2d(dtype=f64),
        state_q_dot: wp.array2d(dtype=f64),
        state_f_n: wp.array2d(dtype=f64),
        x_d: wp.array2d(dtype=f64),
        x_dot_d: wp.array2d(dtype=f64),
        f_d: wp.array2d(dtype=f64),
        q: wp.array2d(dtype=f64),
        q_dot: wp.array2d(dtype=f64),
        f: wp.array2d(dtype=f64),
        q_out: wp.array2d(dtype=f64),
        q_dot_out: wp.array2d(dtype=f64),
        f_n_out: wp.array2d(dtype=f64),
        x_out: wp.array2d(dtype=f64),
        status_out: wp.array(dtype=wp.int8),
    ):
        cycle(chain, prm, lower, upper, lo, hi, K, D, K_P, K_D, state_q, state_q_dot, state_f_n, x_d, x_dot_d, f_d,
              q, q_dot, f, q_out, q_dot_out, f_n_out, x_out, status_out, wp.tid())

    key = f"fdcc_control_cycle_n{n}"
    return wp.Kernel(fdcc_cycle, key=key, module=wp.get_module(f"fdcc_batched.control.fused_cycle.{key}"))


def fused_available(robot: Robot, config: ControllerConfig) -> bool:
    """Whether :class:`FusedCycle` supports this robot and configuration (float64, mapping ``fd`` or ``jt``)."""
    return robot.dtype == torch.float64 and config.mapping in FUSED_MAPPINGS


def _wp_device(device: torch.device) -> str:
    return "cpu" if device.type == "cpu" else f"cuda:{device.index or 0}"


def _rt(T) -> tuple[wp.mat33d, wp.vec3d]:
    T = np.eye(4) if T is None else np.asarray(T, float)
    return wp.mat33d(*T[:3, :3].reshape(-1).tolist()), wp.vec3d(*T[:3, 3].tolist())


class FusedCycle:
    """One FDCC control cycle for ``B`` robots as a single kernel launch.

    Args:
        robot: a float64 robot (device used for the kernel).
        config: the controller configuration; ``mapping`` must be ``fd`` or ``jt``.
        lo / hi: ``(n,)`` command limits (rad): the URDF limits shrunk by ``joint_limit_margin``.
    """

    def __init__(self, robot: Robot, config: ControllerConfig, lo: torch.Tensor, hi: torch.Tensor):
        if not fused_available(robot, config):
            raise ValueError(f"the fused control kernel needs a float64 robot and mapping in {FUSED_MAPPINGS}, got "
                             f"{robot.dtype} and mapping {config.mapping!r}")
        wp.init()
        self.robot = robot
        self.device = _wp_device(robot.device)
        self._chain = chain_data(robot, virtual_body_inertias(robot.spec, config.inertia_model()), self.device)
        self._kernel = _kernel(robot.dof)
        self._config = config
        self._launch: dict[int, wp.Launch] = {}
        self._limits = [wp.from_torch(t.contiguous(), dtype=f64) for t in (robot.lower, robot.upper, lo, hi)]

    def leading_arguments(self, gains: tuple[torch.Tensor, ...]) -> list:
        """The arguments of :func:`cycle_func` before the per-robot arrays: chain, parameters, the four limit
        arrays and ``gains`` ``K, D, K_P, K_D`` (each ``(B, 6)`` or ``(1, 6)`` float64)."""
        return [self._chain, self._make_params(), *self._limits, *(wp.from_torch(g, dtype=f64) for g in gains)]

    def _make_params(self) -> CycleParams:
        config = self._config
        p = CycleParams()
        p.dt = config.dt
        p.iterations = config.iterations
        p.integration = INTEGRATIONS.index(config.integration)
        p.velocity_decay = config.velocity_decay
        p.net_force = NET_FORCES.index(config.net_force)
        p.feedback = FEEDBACKS.index(config.feedback)
        p.max_position_error = config.max_position_error
        p.max_rotation_error = config.max_rotation_error
        p.stiffness_in_C = int(config.stiffness_frame == "controlled")
        p.keep_limit_velocity = int(config.joint_limit_velocity == "keep")
        p.fd = int(config.mapping == "fd")
        p.nullspace_damping = config.nullspace_damping
        p.q_tolerance = config.q_tolerance
        p.max_force = config.max_force
        p.max_torque = config.max_torque
        p.R_EC, p.p_EC = _rt(config.T_E_C)
        p.R_ES, p.p_ES = _rt(config.T_E_S)
        return p

    def __call__(self, gains: tuple[torch.Tensor, ...], state: tuple[torch.Tensor, ...],
                 inputs: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, ...]:
        """Run one cycle.

        Args:
            gains: ``K, D, K_P, K_D``, each ``(B, 6)`` or ``(1, 6)``.
            state: ``q (B, n), q_dot (B, n), f_n (B, 6)`` of the previous cycle.
            inputs: ``x_d (B, 7), x_dot_d (B, 6), f_d (B, 6), q (B, n), q_dot (B, n), f (B, 6)``; float64 on the
                robot's device, shapes already checked (any strides).

        Returns:
            ``q, q_dot (B, n), f_n (B, 6), x (B, 7), status (B,) int8``, new tensors.
        """
        q0 = state[0]
        B, n = q0.shape
        kw = dict(dtype=torch.float64, device=q0.device)
        outs = (torch.empty(B, n, **kw), torch.empty(B, n, **kw), torch.empty(B, 6, **kw), torch.empty(B, 7, **kw),
                torch.empty(B, dtype=torch.int8, device=q0.device))
        tensors = (*gains, *state, *inputs, *outs)
        stream = None if self.device == "cpu" else wp.stream_from_torch(q0.device)
        entry = self._launch.get(B)
        if entry is None:
            arrays = [wp.from_torch(t, dtype=wp.int8 if t.dtype == torch.int8 else f64) for t in tensors]
            cmd = wp.launch(self._kernel, dim=B, device=self.device, record_cmd=True,
                            inputs=[self._chain, self._make_params(), *self._limits, *arrays])
            entry = self._launch[B] = (cmd, [_array_t(t) for t in tensors])
        cmd, views = entry
        # reuse the array descriptors and only repoint them: wp.from_torch costs ~10 µs per array and even a
        # fresh descriptor ~5 µs, which would dominate small batches
        for i, t in enumerate(tensors):
            v = views[i]
            if t.stride(0) * t.element_size() != v.strides[0] or (t.ndim == 2 and t.stride(1) * t.element_size() != v.strides[1]):
                v = views[i] = _array_t(t)
            v.data = t.data_ptr()
            cmd.set_param_at_index_from_ctype(_FIRST_PER_CALL + i, v)
        cmd.launch(stream)
        return outs


_FIRST_PER_CALL = 6  # kernel arguments after chain, prm and the four limit arrays are set per call


@functools.cache
def _array_struct() -> type:
    """The ctypes struct Warp passes for an array argument (what ``wp.array.__ctype__()`` returns)."""
    return type(wp.empty(1, dtype=f64, device="cpu").__ctype__())


def _array_t(t: torch.Tensor):
    """Warp's array descriptor of a float64/int8 torch tensor (no copy, any strides)."""
    size = t.element_size()
    return _array_struct()(data=t.data_ptr(), grad=0, ndim=t.ndim, shape=tuple(t.shape),
                           strides=tuple(s * size for s in t.stride()))
