"""FDCC controller (Algorithm 1): convergence, integration schemes, batching, limits, input rejection."""

import math

import pytest
import torch

from assembly_common.pose import quat_to_rotvec
from fdcc_batched import load_robot, solve_spd
from fdcc_batched.control import FDCC, ControllerConfig, Status, motion_tracking, pose_error
from fdcc_batched.frames import wrench_to_base, wrench_to_sensor
from fdcc_batched.mappings import make_mapping

F64 = torch.float64


def _starts(robot, B, seed, spread=0.3):
    g = torch.Generator().manual_seed(seed)
    lo = torch.clamp(robot.lower, min=-2.5) + 0.3
    hi = torch.clamp(robot.upper, max=2.5) - 0.3
    q0 = lo + (hi - lo) * torch.rand(B, robot.dof, generator=g, dtype=F64)
    qt = q0 + spread * (2 * torch.rand(B, robot.dof, generator=g, dtype=F64) - 1)
    return q0, torch.minimum(torch.maximum(qt, lo), hi)


def _run(ctrl, state, x_d, cycles, f=None):
    B = state.q.shape[0]
    z = torch.zeros(B, 6, dtype=F64)
    f = z if f is None else f
    outs = []
    for _ in range(cycles):
        out = ctrl.step(state, x_d, z, z, state.q, state.q_dot, f)
        state = out.state
        outs.append(out)
    return state, outs


@pytest.mark.parametrize("name", ["ur10", "lwa4p", "kr16_2", "panda"])
def test_free_space_pose_convergence_from_random_starts(name):
    robot = load_robot(name)
    q0, qt = _starts(robot, 6, seed=1)
    ctrl = FDCC(robot, motion_tracking(K=20.0, iterations=50, dt=0.1, nullspace_damping=1.0))
    x_d = ctrl.pose(qt)
    e0 = pose_error(x_d, ctrl.chain(q0)[0])
    state, _ = _run(ctrl, ctrl.initial_state(q0), x_d, 40)
    e = pose_error(x_d, ctrl.chain(state.q)[0])
    assert e0[:, :3].norm(dim=-1).min() > 0.01  # the starts really are away from the targets
    # near-singular starts converge slower along their weak direction (bounded, never unstable)
    for err in (e[:, :3].norm(dim=-1), e[:, 3:].norm(dim=-1)):
        assert err.max() < 1e-3
        assert (err < 1e-5).double().mean() >= 0.8


def _step_response(integration, D):
    """1-D x step of 5 cm for a UR10: the distance travelled along x over time."""
    robot = load_robot("ur10")
    q0 = torch.tensor([[0.0, -1.2, 1.6, -1.97, -1.5708, 0.0]], dtype=F64)
    cfg = ControllerConfig(K=50.0, D=D, dt=0.01, iterations=1, integration=integration, feedback="virtual")
    ctrl = FDCC(robot, cfg)
    x0 = ctrl.pose(q0)
    x_d = x0.clone()
    x_d[:, 0] += 0.05
    state = ctrl.initial_state(q0)
    xs = []
    for _ in range(3000):
        out = ctrl.step(state, x_d, torch.zeros(1, 6, dtype=F64), torch.zeros(1, 6, dtype=F64), state.q,
                        state.q_dot, torch.zeros(1, 6, dtype=F64))
        state = out.state
        xs.append(float(out.x[0, 0] - x0[0, 0]))
    return torch.tensor(xs)


def test_accumulating_overshoots_instantaneous_does_not():
    inst = _step_response("instantaneous", 0.0)
    acc = _step_response("accumulating", 2.0)  # under-damped: zeta = D / (2 sqrt(K m)) ~ 0.14
    assert inst.max() <= 0.05 + 1e-9  # Table 4.2: no overshoot ...
    assert torch.all(torch.diff(inst) >= -1e-12)  # ... and monotone approach
    assert abs(float(inst[-1]) - 0.05) < 1e-3
    assert acc.max() > 0.05 * 1.2  # Table 4.3: velocity build-up overshoots the target
    assert abs(float(acc[-1]) - 0.05) < 2e-3  # but the damped system still settles


@pytest.mark.parametrize("net_force", ["force", "full"])
@pytest.mark.parametrize("fused", [True, False])
@pytest.mark.parametrize("integration", ["instantaneous", "accumulating"])
def test_damping_opposes_the_measured_motion(integration, fused, net_force):
    """D (x_dot^d - x_dot) of eq. 4.1 with x_dot = J q_dot from the measured q_dot (Algorithm 1, step 3), in
    both integration schemes: a moving robot's command with D > 0 differs from D = 0 against the motion."""
    robot = load_robot("ur10")
    g = torch.Generator().manual_seed(11)
    q = robot.sample_configurations(8, g)
    q_dot = 0.3 * (2 * torch.rand(8, robot.dof, generator=g, dtype=F64) - 1)
    z = torch.zeros(8, 6, dtype=F64)
    commands = []
    for D in (0.0, 100.0):
        cfg = ControllerConfig(D=D, K_P=0.01, dt=0.01, integration=integration, net_force=net_force,
                               feedback="measured")
        ctrl = FDCC(robot, cfg, fused=fused)
        state = ctrl.initial_state(q)
        x_d = ctrl.pose(q)  # no spring pull: only the damper acts
        commands.append(ctrl.step(state, x_d, z, z, q, q_dot, z).q)
    _, J, _ = ctrl.chain(q)
    x_dot = (J @ q_dot[..., None])[..., 0]
    dx = (J @ (commands[1] - commands[0])[..., None])[..., 0]  # what the damper adds to the commanded motion
    assert bool((dx.norm(dim=-1) > 1e-6).all())  # D is not inert
    cos = (dx * x_dot).sum(-1) / (dx.norm(dim=-1) * x_dot.norm(dim=-1))
    assert bool((cos < -0.5).all()), cos  # and it opposes the measured end-effector twist


def test_batched_equals_single_robot():
    robot = load_robot("lwa4p")
    q0, qt = _starts(robot, 5, seed=3)
    cfg = ControllerConfig(K=20.0, D=5.0, dt=0.01, iterations=3, integration="accumulating")
    ctrl = FDCC(robot, cfg)
    x_d = ctrl.pose(qt)
    f = torch.linspace(-3, 3, 30, dtype=F64).view(5, 6)
    batched, _ = _run(ctrl, ctrl.initial_state(q0), x_d, 20, f)
    for b in range(5):
        single, _ = _run(ctrl, ctrl.initial_state(q0[b:b + 1]), x_d[b:b + 1], 20, f[b:b + 1])
        torch.testing.assert_close(single.q, batched.q[b:b + 1], rtol=0, atol=1e-12)
        torch.testing.assert_close(single.q_dot, batched.q_dot[b:b + 1], rtol=0, atol=1e-10)


def test_joint_limits_respected_for_unreachable_targets():
    robot = load_robot("kr16_2")
    q0 = torch.zeros(4, 6, dtype=F64)
    q0[:, 1] = -1.0
    q0[:, 2] = 1.0
    ctrl = FDCC(robot, ControllerConfig(K=200.0, D=20.0, dt=0.01, integration="accumulating", iterations=5))
    x_d = ctrl.pose(q0)
    x_d[:, :3] += torch.tensor([[3.0, 0, 0], [0, 3.0, 0], [0, 0, -3.0], [-1.0, 2.0, 2.0]], dtype=F64)
    state, outs = _run(ctrl, ctrl.initial_state(q0), x_d, 300)
    q = torch.stack([o.q for o in outs])
    assert bool((q >= robot.lower - 1e-12).all() and (q <= robot.upper + 1e-12).all())
    at_limit = (q[-1] <= robot.lower + 1e-9) | (q[-1] >= robot.upper - 1e-9)
    assert bool(at_limit.any())  # the targets really drove joints into their limits


def test_bad_inputs_rejected_per_robot():
    robot = load_robot("ur10")
    B = 6
    q0, qt = _starts(robot, B, seed=5)
    ctrl = FDCC(robot, ControllerConfig(K=50.0, D=5.0, dt=0.01, integration="accumulating"))
    x_d = ctrl.pose(qt)
    z = torch.zeros(B, 6, dtype=F64)
    state = ctrl.initial_state(q0)
    clean = ctrl.step(state, x_d, z, z, q0, z, z)
    bad_x, bad_q, bad_f, bad_fd = x_d.clone(), q0.clone(), z.clone(), z.clone()
    bad_x[1, 0] = math.nan
    bad_x[2, 3:] *= 2.0
    bad_q[3, 2] = robot.upper[2] + 1.0
    bad_f[4, 2] = 5000.0
    bad_fd[5, 4] = math.inf
    out = ctrl.step(state, bad_x, z, bad_fd, bad_q, z, bad_f)
    assert out.status.tolist() == [Status.OK, Status.NONFINITE_INPUT, Status.BAD_QUATERNION,
                                   Status.Q_OUT_OF_RANGE, Status.WRENCH_OUT_OF_RANGE, Status.NONFINITE_INPUT]
    torch.testing.assert_close(out.q[0], clean.q[0], rtol=0, atol=0)  # a good robot is unaffected
    torch.testing.assert_close(out.q[1:], state.q[1:], rtol=0, atol=0)  # bad ones hold their command
    assert bool((out.q_dot[1:] == 0).all()) and bool(torch.isfinite(out.q).all())
    with pytest.raises(ValueError, match=r"shape \(6, 7\)"):
        ctrl.step(state, x_d[:, :6], z, z, q0, z, z)
    with pytest.raises(ValueError, match="integration"):
        ControllerConfig(integration="euler")


def test_axis_angle_and_wrench_frames():
    r = torch.tensor([[0.3, -0.2, 0.5], [0.0, 0.0, 1e-12]], dtype=F64)
    angle = r.norm(dim=-1, keepdim=True)
    quat = torch.cat([torch.cos(angle / 2), torch.sin(angle / 2) * r / angle], dim=-1)
    torch.testing.assert_close(quat_to_rotvec(quat), r, rtol=1e-12, atol=1e-15)
    g = torch.Generator().manual_seed(0)
    robot = load_robot("ur10")
    q = robot.sample_configurations(4, g)
    T = robot.fk(q)
    T_E_S = torch.eye(4, dtype=F64)
    T_E_S[:3, 3] = torch.tensor([0.01, 0.02, 0.05], dtype=F64)
    f_S = torch.randn(4, 6, generator=g, dtype=F64)
    p = torch.randn(4, 3, generator=g, dtype=F64)
    torch.testing.assert_close(wrench_to_sensor(wrench_to_base(f_S, T, T_E_S, p), p, T, T_E_S), f_S)


def test_solve_spd_backends_and_fd_mapping_agree():
    g = torch.Generator().manual_seed(2)
    A = torch.randn(64, 7, 7, generator=g, dtype=F64)
    H = A @ A.transpose(-1, -2) + 0.1 * torch.eye(7, dtype=F64)
    b = torch.randn(64, 7, generator=g, dtype=F64)
    torch.testing.assert_close(solve_spd(H, b, backend="warp"), torch.linalg.solve(H, b), rtol=1e-9, atol=1e-9)
    torch.testing.assert_close(solve_spd(H, b, backend="warp"), solve_spd(H, b), rtol=1e-12, atol=1e-12)
    for backend in ("warp", "torch"):
        with pytest.raises(ValueError, match="positive definite"):
            solve_spd(-H, b, backend=backend)
    with pytest.raises(TypeError, match="float64"):
        solve_spd(H.float(), b.float(), backend="warp")
    robot = load_robot("ur10")
    q = robot.sample_configurations(8, g)
    ctrl = FDCC(robot, ControllerConfig(K=0.0, gamma=50.0, net_force="force"))
    T, J, H = ctrl.chain(q)
    f = torch.randn(8, 6, generator=g, dtype=F64)
    ref = make_mapping("fd", gamma=50.0).joint_acceleration(J, f, H)
    torch.testing.assert_close(solve_spd(H, (J.transpose(-1, -2) @ f[..., None])[..., 0], backend="warp"), ref)
