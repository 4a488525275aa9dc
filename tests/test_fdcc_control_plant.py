"""Simulated motion-actuated arms (servo, latency, contact, sensor) and FDCC in closed loop with them."""

import math

import numpy as np
import torch

from assembly_common.pose import pose_from_matrix
from fdcc_batched import load_robot
from fdcc_batched.control import FDCC, compliance_control, free_force_control
from fdcc_batched.plant import PlantConfig, ServoConfig, SimulatedArm, SurfaceConfig, ToolContact, trapezoid
from fdcc_batched.closed_loop import run_closed_loop
from fdcc_batched.plant.servo import servo_init, servo_step

F64 = torch.float64
Q_UR10 = [0.0, -1.2, 1.6, -1.97, -1.5708, 0.0]  # tool pointing down, 0.38 m above the base plane


def test_servo_latency_and_second_order_tracking():
    cfg = ServoConfig(bandwidth_hz=10.0, damping_ratio=1.0, substeps=20, latency_cycles=1)
    lo, hi, vmax = torch.full((1,), -3.0, dtype=F64), torch.full((1,), 3.0, dtype=F64), torch.full((1,), 100.0, dtype=F64)
    s = servo_init(torch.zeros(1, 1, dtype=F64), cfg)
    cmd = torch.full((1, 1), 0.1, dtype=F64)
    s = servo_step(s, cmd, 0.008, cfg, lo, hi, vmax)
    assert float(s.q.abs().max()) == 0.0  # the first cycle still executes the old command
    qs = []
    for _ in range(200):
        s = servo_step(s, cmd, 0.008, cfg, lo, hi, vmax)
        qs.append(float(s.q[0, 0]))
    qs = torch.tensor(qs)
    assert abs(float(qs[-1]) - 0.1) < 1e-6
    # the 2nd-order loop lags: one period after the set point arrived it has not reached it
    assert 0.0 < float(qs[0]) < 0.1
    # a ramp (what FDCC sends) is tracked with a vanishing error thanks to the velocity feed-forward
    s = servo_init(torch.zeros(1, 1, dtype=F64), cfg)
    for k in range(300):
        s = servo_step(s, torch.full((1, 1), 0.5 * 0.008 * (k + 1), dtype=F64), 0.008, cfg, lo, hi, vmax)
    assert abs(float(s.q[0, 0]) - 0.5 * 0.008 * 299) < 0.1 * 0.5 * 0.008  # one cycle behind, little lag beyond
    s = servo_step(s, torch.full((1, 1), 10.0, dtype=F64), 0.008, cfg, lo, hi, vmax)
    for _ in range(100):
        s = servo_step(s, torch.full((1, 1), 10.0, dtype=F64), 0.008, cfg, lo, hi, vmax)
    assert float(s.q.max()) <= 3.0  # joint limit


def test_contact_wrench_normal_spring_and_friction_cone():
    surf = SurfaceConfig(height=0.1, center=(0.8, 0.0), stiffness=1e5, series_stiffness=1e5, damping=0.0)
    contact = ToolContact(surf, [[0.0, 0.0, 0.0]])
    T = torch.eye(4, dtype=F64).repeat(3, 1, 1)
    T[:, 0, 3] = 0.8
    T[:, 2, 3] = torch.tensor([0.12, 0.099, 0.098], dtype=F64)
    tw = torch.zeros(3, 6, dtype=F64)
    tw[2, 0] = 0.05  # sliding along x
    w, gap = contact.wrench(T, tw)
    assert float(w[0].abs().max()) == 0.0 and abs(float(gap[0]) - 0.02) < 1e-6
    k = surf.effective_stiffness
    assert abs(k - 5e4) < 1e-6
    assert abs(float(w[1, 2]) - k * 0.001) < 0.05 and abs(float(w[2, 2]) - k * 0.002) < 0.05
    mu = surf.mu_kinetic + (surf.mu_static - surf.mu_kinetic) * math.exp(-0.05 / surf.stribeck_velocity)
    assert abs(float(w[2, 0]) + mu * float(w[2, 2])) < 1e-3  # Coulomb friction opposes the slip


def test_force_control_converges_to_target_against_a_surface():
    robot = load_robot("ur10")
    q0 = torch.tensor([Q_UR10] * 3, dtype=F64)
    T = robot.fk(q0)
    h = float(T[0, 2, 3]) - 0.005
    k_env = torch.tensor([2e4, 5e4, 1e5], dtype=F64)  # three environment stiffnesses in one batch
    surf = SurfaceConfig(height=h, center=(float(T[0, 0, 3]), float(T[0, 1, 3])))
    arm = SimulatedArm(robot, PlantConfig(rate_hz=125.0, surface=surf, force_noise=0.05), q0, surface_stiffness=k_env)
    ctrl = FDCC(robot, compliance_control(K=0.0, D=0.0, K_P=0.02, dt=0.01, integration="instantaneous"))
    x0 = pose_from_matrix(T)
    f_d = torch.zeros(3, 6, dtype=F64)
    f_d[:, 2] = -15.0  # push down with 15 N
    z = torch.zeros(3, 6, dtype=F64)
    log = run_closed_loop(ctrl, arm, 600, lambda k, t: (x0, z, f_d), log=("f_contact", "gap"))
    fz = log["f_contact"][-100:, :, 2]
    assert bool((log["gap"][-1] < 0).all())
    assert float((fz.mean(0) - 15.0).abs().max()) < 0.3
    assert float(fz.std(0).max()) < 0.5


def test_bounded_joint_velocities_when_pulled_through_a_singularity():
    """Fig. 5.17 as a test: FDCC stays bounded at the LWA4P's workspace limit, JI admittance does not."""
    robot = load_robot("lwa4p")
    q0 = torch.tensor([[0.0, 0.5, 1.2, 0.0, 0.8, 0.0]], dtype=F64)
    pull = trapezoid((20.0, 0.0, 0.0), 0.5, 1.5, 8.0, 9.0)
    peaks = {}
    for mapping in ("fd", "ji"):
        arm = SimulatedArm(robot, PlantConfig(rate_hz=100.0), q0)
        cfg = free_force_control(K_P=1.0, dt=0.01, integration="accumulating", D=(60, 60, 60, 3, 3, 3), mapping=mapping)
        ctrl = FDCC(robot, cfg)
        z = torch.zeros(1, 6, dtype=F64)
        x0 = ctrl.pose(q0)
        log = run_closed_loop(ctrl, arm, 700, lambda k, t: (x0, z, z), person=lambda t: torch.tensor(pull.force(t)),
                              log=("q_cmd", "x"))
        qd = torch.diff(log["q_cmd"][:, 0], dim=0) * 100.0
        peaks[mapping] = float(qd.abs().max())
        if mapping == "fd":
            reach = log["x"][:, 0, :3].norm(dim=-1)
            assert float(reach.max()) > 0.645  # pulled out to the workspace limit (0.655 m)
            assert bool(torch.isfinite(log["q_cmd"]).all())
            assert float(torch.diff(qd, dim=0).abs().max()) < 1.0  # smooth: < 1 rad/s change per cycle
    assert peaks["fd"] < 6.0
    assert peaks["ji"] > 10 * peaks["fd"]


def test_stability_theory_matches_the_analytic_delay_loop():
    """Ideal servo, no contact damping: z_{k+1} = z_k - a z_{k-1} is stable iff a = g k < 1."""
    from fdcc_batched.plant.stability import cycle_matrix, theory_gain_limit

    fast = ServoConfig(bandwidth_hz=200.0, damping_ratio=1.0, substeps=40, latency_cycles=1)
    for k in (1e3, 1e5):
        assert abs(theory_gain_limit(k, 0.0, 1 / 125, fast) * k - 1.0) < 5e-3
    slow = ServoConfig(bandwidth_hz=20.0, substeps=4, latency_cycles=1)
    a_damped = theory_gain_limit(1e3, 50.0, 1 / 125, slow) * 1e3
    assert a_damped < 0.5  # contact damping (c / T >> k) dominates a soft surface
    A = cycle_matrix(0.5 / 1e4, 1e4, 0.0, 1 / 125, fast)
    assert abs(np.abs(np.linalg.eigvals(A)).max() - math.sqrt(0.5)) < 0.02  # |z| = sqrt(a) for z^2 - z + a


def test_stability_classification_of_synthetic_traces():
    from fdcc_batched.plant.stability import CLASSES, classify, largest_stable

    T = 400
    t = np.arange(T)[:, None]
    settle = 10.0 * (1 - np.exp(-t / 20.0))
    slow = 10.0 * (1 - np.exp(-t / 2000.0))
    ring = 10.0 + 8.0 * np.sin(2.1 * t)
    bounce = np.where(t % 6 < 3, 25.0, 0.0)
    runaway = 10.0 + 0.5 * t
    f = np.concatenate([settle, slow, ring, bounce, runaway, np.zeros((T, 1))], axis=1)
    gap = np.where(f > 0, -1e-4, 1e-4)
    gap[:, :3] = -1e-4
    gap[:, 4] = -1e-4
    cls = classify(f, gap, target=10.0, tol=1.0, window=100)
    assert [CLASSES[c] for c in cls] == ["stable", "settling", "unstable", "unstable", "unstable",
                                         "no_contact"]
    grid = np.array([[3], [1], [0], [0], [2], [0]])  # ascending gains: no contact, settling, stable x2, unstable, stable
    assert largest_stable(grid, np.arange(6.0))[0] == 3.0
