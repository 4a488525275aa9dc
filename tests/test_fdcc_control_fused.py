"""The fused control-cycle kernel gives the torch reference path's commands (1e-9, float64) for every controller
configuration the other tests exercise, for all robots, including bad inputs, joint limits and the Panda."""

import math
import zlib

import pytest
import torch

from fdcc_batched import load_robot
from fdcc_batched.control import FDCC, ControllerConfig, Status, compliance_control, free_force_control, motion_tracking
from fdcc_batched.control.fused_cycle import FusedCycle

F64 = torch.float64
ROBOTS = ["ur10", "lwa4p", "kr16_2", "panda"]
T_E_C = ((1.0, 0.0, 0.0, 0.02), (0.0, 0.0, -1.0, -0.01), (0.0, 1.0, 0.0, 0.12), (0.0, 0.0, 0.0, 1.0))
T_E_S = ((0.0, -1.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.01), (0.0, 0.0, 1.0, 0.04), (0.0, 0.0, 0.0, 1.0))

CONFIGS = {
    "ik_solver": motion_tracking(K=20.0, iterations=50, dt=0.1, nullspace_damping=1.0),
    "step_instantaneous": ControllerConfig(K=50.0, D=0.0, dt=0.01, integration="instantaneous"),
    "step_accumulating": ControllerConfig(K=50.0, D=2.0, dt=0.01, integration="accumulating"),
    "batched_full": ControllerConfig(K=20.0, D=5.0, dt=0.01, iterations=3, integration="accumulating"),
    "limits": ControllerConfig(K=200.0, D=20.0, dt=0.01, integration="accumulating", iterations=5,
                               joint_limit_margin=0.01),
    "force_contact": compliance_control(K=0.0, D=0.0, K_P=0.02, dt=0.01, integration="instantaneous"),
    "free_force_pd": free_force_control(K_P=1.0, dt=0.01, integration="accumulating", D=(60, 60, 60, 3, 3, 3),
                                        K_D=(0.01, 0.01, 0.01, 0.001, 0.001, 0.001), nullspace_damping=2.0),
    "compliance_measured": compliance_control(K=(500, 400, 300, 20, 20, 10), D=50.0, K_P=0.05, dt=0.01,
                                              feedback="measured", iterations=2, T_E_C=T_E_C, T_E_S=T_E_S),
    "jt_waypoints": motion_tracking(K=5.0, iterations=10, dt=0.1, mapping="jt", T_E_C=T_E_C),
    "gamma_low_measured_inst": ControllerConfig(gamma=2.0, K=100.0, D=10.0, K_P=(1, 1, 1, 0.5, 0.5, 0.5), dt=0.02,
                                                feedback="measured", iterations=4, T_E_S=T_E_S),
}


def _inputs(robot, B, g, spread):
    lo = torch.clamp(robot.lower, min=-2.5) + 0.2
    hi = torch.clamp(robot.upper, max=2.5) - 0.2
    q = lo + (hi - lo) * torch.rand(B, robot.dof, generator=g, dtype=F64)
    q[: B // 4] = robot.lower + 0.005  # a quarter starts right at the lower limits
    return q, q + spread * torch.randn(B, robot.dof, generator=g, dtype=F64)


def _poison(x_d, f_d, q, f, robot):
    """Bad inputs in rows 1..5 of each kind the controller must reject per robot."""
    x_d, f_d, q, f = x_d.clone(), f_d.clone(), q.clone(), f.clone()
    x_d[1, 0] = math.nan
    x_d[2, 3:] *= 1.5
    q[3, 1] = robot.upper[1] + 1.0
    f[4, 0] = 1e4
    f_d[5, 5] = -math.inf
    return x_d, f_d, q, f


def _compare(a, b, what):
    for name in ("q", "q_dot", "f_n", "x"):
        diff = float((getattr(a, name) - getattr(b, name)).abs().max())
        assert diff <= 1e-9, f"{what}: {name} differs by {diff:.3e}"
    assert torch.equal(a.status, b.status), what


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("cfg_name", sorted(CONFIGS))
def test_fused_cycle_equals_torch_reference(name, cfg_name):
    robot = load_robot(name)
    cfg = CONFIGS[cfg_name]
    B = 12
    g = torch.Generator().manual_seed(zlib.crc32(f"{name}/{cfg_name}".encode()))
    gains = {"K_P": cfg.K_P[0] * (0.5 + torch.rand(B, 6, generator=g, dtype=F64))} if "full" in cfg_name else None
    fused = FDCC(robot, cfg, gains=gains)
    ref = FDCC(robot, cfg, fused=False, fused_kinematics=False, gains=gains)  # torch + pytorch-kinematics
    assert fused.fused and not ref.fused
    q0, q_target = _inputs(robot, B, g, spread=0.4 if cfg_name == "limits" else 0.2)
    x_d = ref.pose(torch.minimum(torch.maximum(q_target, robot.lower), robot.upper))
    if cfg_name == "limits":
        x_d[:, :3] += 2.0  # out of reach: joints run into their limits
    x_dot_d = 0.05 * torch.randn(B, 6, generator=g, dtype=F64)
    f_d = 5.0 * torch.randn(B, 6, generator=g, dtype=F64)
    s_fused = s_ref = fused.initial_state(q0)
    for cycle in range(4):
        q_meas = torch.minimum(torch.maximum(s_ref.q + 1e-3 * torch.randn(B, robot.dof, generator=g, dtype=F64),
                                             robot.lower), robot.upper)
        qd_meas = 0.1 * torch.randn(B, robot.dof, generator=g, dtype=F64)
        f = 3.0 * torch.randn(B, 6, generator=g, dtype=F64)
        args = (x_d, x_dot_d, f_d, q_meas, qd_meas, f)
        if cycle == 2:
            xd_bad, fd_bad, q_bad, f_bad = _poison(x_d, f_d, q_meas, f, robot)
            args = (xd_bad, x_dot_d, fd_bad, q_bad, qd_meas, f_bad)
        a = fused.step(s_fused, *args)
        b = ref.step(s_ref, *args)
        _compare(a, b, f"{name}/{cfg_name} cycle {cycle}")
        if cycle == 2:
            assert a.status[1:6].tolist() == [Status.NONFINITE_INPUT, Status.BAD_QUATERNION, Status.Q_OUT_OF_RANGE,
                                              Status.WRENCH_OUT_OF_RANGE, Status.NONFINITE_INPUT]
        s_fused, s_ref = a.state, b.state
    if cfg_name == "limits":
        lo, hi = robot.lower + 0.01, robot.upper - 0.01
        assert bool(((s_fused.q <= lo + 1e-12) | (s_fused.q >= hi - 1e-12)).any())  # the clamp was exercised
        assert bool(((s_fused.q >= lo - 1e-12) & (s_fused.q <= hi + 1e-12)).all())


def test_fused_is_default_and_refuses_what_it_cannot_run():
    ur10 = load_robot("ur10")
    assert FDCC(ur10, ControllerConfig()).fused
    assert not FDCC(ur10, ControllerConfig(mapping="dls")).fused  # falls back to the torch path
    assert not FDCC(load_robot("ur10", dtype=torch.float32), ControllerConfig()).fused
    with pytest.raises(ValueError, match="float64 robot and mapping"):
        FDCC(ur10, ControllerConfig(mapping="sdls"), fused=True)
    with pytest.raises(ValueError, match="float64 robot and mapping"):
        FusedCycle(ur10, ControllerConfig(mapping="ji"), ur10.lower, ur10.upper)
    ctrl = FDCC(ur10, ControllerConfig(), gains={"K": torch.ones(3, 6, dtype=F64)})
    s = ctrl.initial_state(torch.zeros(2, 6, dtype=F64))
    z = torch.zeros(2, 6, dtype=F64)
    with pytest.raises(ValueError, match="3 rows for a batch of 2"):
        ctrl.step(s, ctrl.pose(s.q), z, z, s.q, s.q_dot, z)
