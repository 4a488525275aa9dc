"""Skill controllers: frames (eq. 3.25/3.27/3.28), the arm-held plant, FDCC's free-part response, trials."""

import hashlib
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import warp as wp

from fdcc_batched.frames import offset_jacobian, wrench_to_sensor
from fdcc_batched.plant.servo import ServoConfig
from fdcc_batched.robot import load_robot
from skill_controller import ArmHeldPlant, CellConfig, SensorConfig
from skill_controller.arm_loop import ArmLoop
from skill_controller.config import ASSET_DIR, shipped_checkpoint
from skill_controller.controller import SkillController, SkillControllerConfig, SkillWrenchFDCC
from skill_controller.frames import part_pose, part_twist, skill_wrench_to_base, skill_wrench_to_flange
from skill_controller.plant import sensor_wrench_kernel, transform
from skill_controller.trials import run_trials
from skill_model.checkpoint import load_skill_model
from skill_model.model import ModelConfig
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model
from warp_assembly.sim import AssemblySim
from warp_assembly.sim.coupling import CouplingConfig
from warp_assembly.tasks.library import make_task

F64 = torch.float64
QUIET = SensorConfig(force_noise=0.0, torque_noise=0.0, cutoff_hz=math.inf)


@pytest.fixture(scope="module")
def toy():
    return make_task("toy_brick")


def _T(p, rotvec):
    return transform(list(p) + list(rotvec))


# ---------------------------------------------------------------- frames, hand-computed
def test_part_pose_and_twist_by_hand():
    # O: 1 m along x of B, turned 90 deg about z; E: above O, tool down (180 deg about x);
    # A: 0.1 m along E's z (below the flange), same orientation as E
    T_B_O = _T((1.0, 0.0, 0.0), (0, 0, math.pi / 2))[None]
    T_B_E = _T((1.0, 0.2, 0.5), (math.pi, 0, 0))[None]
    T_E_A = _T((0.0, 0.0, 0.1), (0, 0, 0))
    x = part_pose(T_B_E, T_E_A, T_B_O)[0]
    # A in B: (1, 0.2, 0.4); in O (rotated +90 deg about z): x_O = y_B, y_O = -(x_B - 1)
    torch.testing.assert_close(x[:3], torch.tensor([0.2, 0.0, 0.4], dtype=F64), atol=1e-12, rtol=0)
    # R_O_A = R_z(-90) R_x(180): a rotation by pi about the axis (1, -1, 0)/sqrt(2) ... as a quaternion
    s = math.sqrt(0.5)
    q_ref = torch.tensor([0.0, s, -s, 0.0], dtype=F64)
    assert min((x[3:] - q_ref).norm(), (x[3:] + q_ref).norm()) < 1e-12
    # E moves with v = (0.1, 0, 0) and spins about base z at 1 rad/s: A at r = (0, 0, -0.1) from E
    twist_E = torch.tensor([[0.1, 0.0, 0.0, 0.0, 0.0, 1.0]], dtype=F64)
    xd = part_twist(T_B_E, twist_E, T_E_A, T_B_O)[0]
    # v_A = v + w x r = (0.1, 0, 0) (w parallel to r); in O: (0, -0.1, 0); omega in O: (0, 0, 1)
    torch.testing.assert_close(xd, torch.tensor([0.0, -0.1, 0.0, 0.0, 0.0, 1.0], dtype=F64), atol=1e-12, rtol=0)
    # that rotation by pi about (1, -1, 0)/sqrt(2) cannot tell q from a qx <-> qy swap (it is -q) or from its
    # inverse; a generic one can: A turned 120 deg about a = (2, 3, 6)/7 in O, so q = (cos 60, a sin 60)
    a = torch.tensor([2.0, 3.0, 6.0], dtype=F64) / 7.0
    T_O_A = _T((0.2, 0.0, 0.4), (a * 2 * math.pi / 3).tolist())
    T_B_E = (T_B_O[0] @ T_O_A @ torch.linalg.inv(T_E_A))[None]
    x = part_pose(T_B_E, T_E_A, T_B_O)[0]
    r3 = math.sqrt(3.0)
    q_ref = torch.tensor([0.5, r3 / 7, 3 * r3 / 14, 3 * r3 / 7], dtype=F64)
    assert len({round(abs(float(c)), 6) for c in q_ref}) == 4  # every component tells itself apart
    torch.testing.assert_close(x, torch.cat([torch.tensor([0.2, 0.0, 0.4], dtype=F64), q_ref]), atol=1e-12, rtol=0)
    # a translating flange (no spin): v_A = v_E, rotated into O by -90 deg about z
    xd = part_twist(T_B_E, torch.tensor([[0.1, 0.2, 0.3, 0.0, 0.0, 0.0]], dtype=F64), T_E_A, T_B_O)[0]
    torch.testing.assert_close(xd, torch.tensor([0.2, -0.1, 0.3, 0.0, 0.0, 0.0], dtype=F64), atol=1e-12, rtol=0)


def test_eq_3_25_by_hand_and_equivalent_to_control_at_A():
    T_B_O = _T((0.5, 0.1, 0.2), (0, 0, 0.3))[None]
    T_B_E = (_T((0.6, 0.1, 0.5), (0, 0, 0.3)) @ _T((0, 0, 0), (math.pi, 0, 0)))[None]  # yawed like O, tool down
    T_E_A = _T((0.0, 0.0, 0.1), (0, 0, 0))
    # a pure force along O's x at A: in E (tool down, same yaw) it is along E's x, and it acts 0.1 m
    # along E's z, so tau_E = r x f = (0, 0, 0.1) x (f, 0, 0) = (0, 0.1 f, 0)
    f_h = torch.tensor([[2.0, 0.0, 0.0, 0.0, 0.0, 0.0]], dtype=F64)
    f_E = skill_wrench_to_flange(f_h, T_B_E, T_E_A, T_B_O)[0]
    torch.testing.assert_close(f_E, torch.tensor([2.0, 0.0, 0.0, 0.0, 0.2, 0.0], dtype=F64), atol=1e-12, rtol=0)
    # on a real arm: J_E^T (eq. 3.25 in base axes) equals J_A^T (the wrench at A), for a general wrench
    robot = load_robot("ur10e")
    q = torch.tensor([[0.3, -1.9, 2.1, -1.77, -1.5708, 0.4]], dtype=F64)
    kin = robot.kinematics(q)
    T_E_A = _T((0.01, -0.005, 0.12), (math.pi, 0.1, 0.2))
    f_h = torch.tensor([[1.0, -2.0, 3.0, 0.1, -0.2, 0.3]], dtype=F64)
    f_E = skill_wrench_to_flange(f_h, kin.T_B_E, T_E_A, T_B_O)
    R = kin.T_B_E[:, :3, :3]
    f_E_B = torch.cat([(R @ f_E[:, :3, None])[..., 0], (R @ f_E[:, 3:, None])[..., 0]], 1)
    J_A = offset_jacobian(kin.J, (kin.T_B_E @ T_E_A)[:, :3, 3] - kin.T_B_E[:, :3, 3])
    tau_E = (kin.J.transpose(1, 2) @ f_E_B[..., None])[..., 0]
    tau_A = (J_A.transpose(1, 2) @ skill_wrench_to_base(f_h, T_B_O)[..., None])[..., 0]
    torch.testing.assert_close(tau_E, tau_A, atol=1e-12, rtol=0)


def test_ur10e_matches_its_dh_parameters():
    T = load_robot("ur10e").fk(torch.zeros(1, 6, dtype=F64))[0]
    d1, a2, a3, d4, d5, d6 = 0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655
    torch.testing.assert_close(T[:3, 3], torch.tensor([-a2 - a3, d4 + d6, d1 - d5], dtype=F64), atol=1e-9, rtol=0)


# ---------------------------------------------------------------- the plant and FDCC
def _free_start(B):
    return torch.tensor([[0.03, 0.0, 0.06, 1.0, 0.0, 0.0, 0.0]]).repeat(B, 1)  # 5 cm above everything


def test_free_space_response_equals_the_free_part_simulator(toy):
    """FDCC's damping D = (d_lin, d_rot) of eq. 3.7: the held part's steady twist is f_h / d."""
    B = 2
    plant = ArmHeldPlant(toy, CellConfig(sensor=QUIET), B, threads=1)
    q0 = plant.reset(_free_start(B))
    p = toy.sim_params
    ctl = SkillWrenchFDCC(plant, (p.d_lin, p.d_rot), plant.T_B_O.expand(B, 4, 4).clone())
    ctl.reset(q0)
    f_h = torch.tensor([[5.0, -3.0, 2.0, 0.02, 0.01, -0.03], [-4.0, 1.0, 0.0, 0.0, -0.02, 0.0]])
    for _ in range(250):  # 0.5 s: many response times and servo time constants
        plant.step(ctl.step(plant.measure(), f_h))
    s = plant.part_state()
    ref = torch.cat([f_h[:, :3] / p.d_lin, f_h[:, 3:] / p.d_rot], 1)
    assert (s.status == 0).all() and (ctl.status == 0).all()
    torch.testing.assert_close(s.x_dot, ref, rtol=0.01, atol=1e-6)


def test_time_scale_stretches_ticks_and_damping(toy):
    model = load_skill_model(shipped_checkpoint("toy_brick"))
    B = 1
    plant = ArmHeldPlant(toy, CellConfig(sensor=QUIET), B, threads=1)
    slow = SkillController(model, toy, plant, SkillControllerConfig(time_scale=2.0))
    fast = SkillController(model, toy, plant, SkillControllerConfig())
    assert slow.tick_cycles == 2 * fast.tick_cycles
    assert slow.wrench.fdcc.config.D[0] == pytest.approx(2 * fast.wrench.fdcc.config.D[0])



def test_time_scale_feeds_the_skill_s_times_the_part_twist(toy):
    """Section 5.3.3: a strategy slowed ``s`` times moves ``s`` times slower, so the skill is fed ``s x_dot``,
    the twist of its own pace. The policy's inputs are read at a tick for a flange twist set by hand: the pose
    is the same at any ``s``, the twist ``s`` times the part's twist in O (eq. 3.28, checked by hand above)."""
    model = load_skill_model(shipped_checkpoint("toy_brick"))
    B = 2
    plant = ArmHeldPlant(toy, CellConfig(sensor=QUIET), B, threads=1)
    q0 = plant.reset(_free_start(B))
    twist_E = torch.tensor([[0.01, -0.02, 0.005, 0.1, -0.05, 0.2], [-0.03, 0.0, 0.01, 0.0, 0.3, -0.1]], dtype=F64)
    m = replace(plant.measure(), twist_E=twist_E)
    seen = {}
    for s in (1.0, 2.0):
        ctl = SkillController(model, toy, plant, SkillControllerConfig(time_scale=s))
        ctl.reset(q0)
        act, calls = ctl.policy.act, []

        def spy(x, x_dot, f_prev, act=act, calls=calls):
            calls.append((x.clone(), x_dot.clone()))
            return act(x, x_dot, f_prev)

        ctl.policy.act = spy
        ctl.step(m)  # cycle 0 is a tick
        assert len(calls) == 1
        x_dot_O = part_twist(m.T_B_E, twist_E, plant.T_E_A, ctl.T_B_O_belief)
        assert x_dot_O.abs().max() > 0.01
        torch.testing.assert_close(calls[0][1].double(), s * x_dot_O, rtol=1e-6, atol=1e-7)
        seen[s] = calls[0]
    torch.testing.assert_close(seen[2.0][0], seen[1.0][0], rtol=0, atol=0)  # same belief, same pose
    torch.testing.assert_close(seen[2.0][1], 2.0 * seen[1.0][1], rtol=1e-6, atol=1e-7)

def _ideal_cell():
    return CellConfig(sensor=QUIET, servo=ServoConfig(bandwidth_hz=400.0, damping_ratio=1.0, substeps=8, latency_cycles=0),
                      coupling=CouplingConfig(k_lin=1e6, k_rot=1e4, c_lin=2e3, c_rot=5.0))


def test_ideal_arm_reproduces_the_free_part_trajectory(toy):
    """Infinite-bandwidth-like servos, no latency, a very stiff coupling: the arm-held part follows a
    recorded f_h sequence as the free part does in the simulator run at the same step (2 ms).

    Tolerance 0.3 mm over a 1 s, 10-20 mm path through free space into contact: what remains is the FDCC
    response time (5 ms at ~2 cm/s = 0.1 mm lag) and the servo's 2.5 ms time constant.
    """
    B = 3
    g = torch.Generator().manual_seed(3)
    starts = toy.sample_start_poses(B, g)
    plant = ArmHeldPlant(toy, _ideal_cell(), B, threads=1)
    q0 = plant.reset(starts)
    p = toy.sim_params
    ctl = SkillWrenchFDCC(plant, (p.d_lin, p.d_rot), plant.T_B_O.expand(B, 4, 4).clone())
    ctl.reset(q0)
    free = AssemblySim(toy, B, params=replace(p, frame_dt=plant.period, substeps=1), threads=1)
    free.reset(starts)
    # a push towards and into the pocket, changing every 100 ms as a skill's would
    steps = torch.tensor([[-20.0, 0.0, -8.0, 0.0, 0.3, 0.0], [-15.0, 2.0, -12.0, 0.1, 0.0, 0.0],
                          [-25.0, -2.0, -5.0, 0.0, -0.2, 0.1]])
    worst = 0.0
    for k in range(500):
        f_h = steps[(k // 50) % 3].expand(B, 6)
        plant.step(ctl.step(plant.measure(), f_h))
        s_free = free.step(f_h)
        worst = max(worst, float((plant.part_state().x[:, :3] - s_free.x[:, :3]).norm(dim=1).max()))
    travel = float((s_free.x[:, :3] - starts[:, :3]).norm(dim=1).min())
    assert travel > 5e-3  # it did move (and touched: the starts are near first contact)
    assert worst < 3e-4, worst


def test_sensor_reads_minus_the_contact_wrench_at_rest():
    peg = make_task("peg_in_hole")
    B = 2
    plant = ArmHeldPlant(peg, CellConfig(sensor=QUIET), B, threads=1)
    # 12 mm beside the 8 mm hole, 2 mm above the plate: pressed down, the peg rests on the top face
    q0 = plant.reset(torch.tensor([[0.012, 0.0, 0.022, 1.0, 0.0, 0.0, 0.0]]).repeat(B, 1))
    p = peg.sim_params
    ctl = SkillWrenchFDCC(plant, (p.d_lin, p.d_rot), plant.T_B_O.expand(B, 4, 4).clone())
    ctl.reset(q0)
    f_h = torch.tensor([[0.0, 0.0, -15.0, 0.0, 0.0, 0.0], [2.0, -1.0, -8.0, 0.0, 0.0, 0.0]])  # friction holds 2.2 N
    for _ in range(750):
        plant.step(ctl.step(plant.measure(), f_h))
    s = plant.part_state()
    assert (s.status == 0).all() and (s.contacts > 0).all()
    assert float(s.x_dot[:, :3].abs().max()) < 1e-4  # at rest (a slow yaw creep of < 2 mrad/s remains)
    m = plant.measure()
    # sensor (S = E axes, about E) back to O axes about A
    T = m.T_B_E
    R_O_B = plant.T_B_O[:3, :3].T
    R = T[:, :3, :3]
    f_B = (R @ m.f[:, :3, None])[..., 0]
    tau_B = (R @ m.f[:, 3:, None])[..., 0] + torch.linalg.cross(T[:, :3, 3] - (T @ plant.T_E_A)[:, :3, 3], f_B, dim=-1)
    f_O = torch.cat([(R_O_B @ f_B[..., None])[..., 0], (R_O_B @ tau_B[..., None])[..., 0]], 1)
    torch.testing.assert_close(f_O.float(), -s.contact_wrench, atol=0.05, rtol=0.01)
    torch.testing.assert_close(f_O[:, :3].float(), f_h[:, :3], atol=0.05, rtol=0.01)


@pytest.mark.parametrize("k_lin", [2e3, 5e4, 1e6])
def test_coupling_is_stable_over_its_stiffness_range(toy, k_lin):
    """500 Hz, pushing into contact: no world flagged, stretch bounded by F / k."""
    B = 2
    cell = CellConfig(sensor=QUIET, coupling=CouplingConfig(k_lin=k_lin, k_rot=k_lin / 25, c_lin=2 * math.sqrt(k_lin * 0.1) + 10))
    plant = ArmHeldPlant(toy, cell, B, threads=1)
    q0 = plant.reset(toy.sample_start_poses(B, torch.Generator().manual_seed(1)))
    p = toy.sim_params
    ctl = SkillWrenchFDCC(plant, (p.d_lin, p.d_rot), plant.T_B_O.expand(B, 4, 4).clone())
    ctl.reset(q0)
    f_h = torch.tensor([[-20.0, 0.0, -10.0, 0.0, 0.0, 0.0]]).expand(B, 6)
    for _ in range(750):
        plant.step(ctl.step(plant.measure(), f_h))
    s = plant.part_state()
    assert (s.status == 0).all() and (ctl.status == 0).all()
    stretch = (plant._target_x[:, :3] - s.x[:, :3]).norm(dim=1)
    assert float(stretch.max()) < 2.0 * 25.0 / k_lin + 1e-5


def test_overstretched_coupling_flags_only_that_world(toy):
    B = 3
    cell = CellConfig(sensor=QUIET)
    plant = ArmHeldPlant(toy, cell, B, threads=1)
    plant.reset(_free_start(B))
    x, xd = plant._target()
    x = x.clone()
    x[1, 0] += 0.05  # the flange of world 1 jumps 5 cm: beyond max_stretch (1 cm)
    s = plant.sim.step(torch.zeros(B, 6), x, xd)
    assert s.status.tolist() == [0, 5, 0]
    assert plant.sim.unstable() == {1: "coupling"}


# ---------------------------------------------------------------- the controller with a skill
@pytest.fixture(scope="module")
def shipped():
    return load_skill_model(shipped_checkpoint("toy_brick"))


def test_batched_trials_equal_one_by_one(toy, shipped):
    starts = toy.sample_start_poses(3, torch.Generator().manual_seed(5))
    cfg = SkillControllerConfig(mode="mean", belief_position_error=0.0, belief_angle_error=0.0, intensity=2.0)
    cell = CellConfig(sensor=QUIET)
    batched = run_trials(shipped, toy, starts, cell, cfg, time_limit=0.6, batch=3, record_worlds=3, threads=1)
    for i in range(3):
        one = run_trials(shipped, toy, starts[i:i + 1], cell, cfg, time_limit=0.6, batch=1, record_worlds=1, threads=1)
        np.testing.assert_allclose(one.trace["x"][:, 0], batched.trace["x"][:, i], atol=2e-6)
        # float32 LSTM (25 priming steps for the padded shipped skill) rounds differently at batch 1 and 3: ~1e-5
        np.testing.assert_allclose(one.trace["f_h"][:, 0], batched.trace["f_h"][:, i], rtol=2e-5, atol=1e-4)


def test_nan_sensor_reading_flags_that_world_only(toy, shipped):
    B = 3
    plant = ArmHeldPlant(toy, CellConfig(sensor=QUIET), B, threads=1)
    q0 = plant.reset(toy.sample_start_poses(B, torch.Generator().manual_seed(2)))
    ctl = SkillController(shipped, toy, plant, SkillControllerConfig(mode="mean", intensity=2.0))
    ctl.reset(q0)
    ref_plant = ArmHeldPlant(toy, CellConfig(sensor=QUIET), B, threads=1)
    ref_plant.reset(toy.sample_start_poses(B, torch.Generator().manual_seed(2)))
    ref = SkillController(shipped, toy, ref_plant, SkillControllerConfig(mode="mean", intensity=2.0))
    ref.reset(q0)
    for k in range(60):
        m, mr = plant.measure(), ref_plant.measure()
        if k == 30:
            f = m.f.clone()
            f[1, 2] = float("nan")
            m = replace(m, f=f)
        q, qr = ctl.step(m), ref.step(mr)
        if k == 30:
            assert ctl.status.tolist() == [0, 1, 0]  # NONFINITE_INPUT for world 1 only
        assert torch.isfinite(q).all()
        torch.testing.assert_close(q[[0, 2]], qr[[0, 2]], atol=0, rtol=0)
        plant.step(q)
        ref_plant.step(qr)


def test_clear_errors_for_mismatched_skills_and_robots(toy, shipped):
    demos = synthetic_demos(2, seed=0, min_steps=40, max_steps=50)
    other = build_model(ModelConfig(units=4, k=2, features=("x", "x_dot")), demos, seed=0).eval()
    plant = ArmHeldPlant(toy, CellConfig(sensor=QUIET), 1, threads=1)
    with pytest.raises(ValueError, match="features"):
        SkillController(other, toy, plant)
    with pytest.raises(ValueError, match="skill is for 'peg_in_hole'"):
        SkillController(shipped, make_task("peg_in_hole"), plant)
    with pytest.raises(ValueError, match="q_seed"):
        ArmHeldPlant(toy, CellConfig(robot="panda"), 1)
    far = ArmHeldPlant(toy, CellConfig(T_B_O=(3.0, 0.0, 0.25, 0.0, 0.0, 0.0)), 2, threads=1)
    with pytest.raises(RuntimeError, match="out of reach"):
        far.reset(_free_start(2))
    with pytest.raises(ValueError, match="whole number"):
        SkillController(shipped, toy, plant, SkillControllerConfig(skill_rate_hz=300.0))


@pytest.mark.parametrize("task", ["toy_brick", "satellite_cube"])
def test_shipped_checkpoint_and_its_sidecar(task):
    path = shipped_checkpoint(task)
    model = load_skill_model(path)  # the current model code reads it
    side = json.loads((ASSET_DIR / f"{task}_skill.json").read_text())
    assert path.stat().st_size <= 300_000
    assert hashlib.sha256(path.read_bytes()).hexdigest() == side["sha256"]
    assert side["task"] == task and side["model_config"] == model.config.to_dict()
    assert sum(p.numel() for p in model.parameters()) == side["parameters"]
    assert {"record", "train", "export"} <= set(side["commands"]) and isinstance(side["seed"], int)
    assert f"seed={side['seed']}" in side["commands"]["train"] or side["seed"] == 0  # the seed it was trained with
    assert 0.8 <= side["evaluation"]["free_part"]["success_rate"] <= 1.0
    assert 0.8 <= side["evaluation"]["arm"]["success_rate"] <= 1.0
    assert side["evaluation"]["arm"]["trials"] >= 1000
    # weights-only: no optimiser or RNG state ships
    payload = torch.load(path, map_location="cpu", weights_only=True)
    assert {"model_state", "model_config", "input_standardiser", "label_standardiser"} <= set(payload)
    assert not {"optimiser", "sampler_rng", "dropout_rng"} & set(payload)


def test_default_intensity_is_the_shipped_skills_own():
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from skill_controller.config import controller_from_dict

    with initialize_config_dir(str(Path(__file__).resolve().parents[1] / "configs"), version_base=None):
        for task, expected in (("toy_brick", 1.0), ("satellite_cube_uncertain", 1.0), ("satellite_cube", 1.0)):
            cfg = compose("eval_skill_controller", overrides=[f"task={task}"])
            ctl = controller_from_dict(OmegaConf.to_container(cfg.controller, resolve=True))
            assert ctl.intensity == (expected,) * 6, task


def test_windowed_controller_equals_the_carried_one_while_the_window_holds_the_whole_trial(toy, shipped):
    """A window longer than the trial's ticks sees the whole history from a zero state, as the carried state does
    (the shipped skill is padded: both start with its rest rows); a short window gives another skill."""
    starts = toy.sample_start_poses(2, torch.Generator().manual_seed(7))
    cell = CellConfig(sensor=QUIET)
    base = SkillControllerConfig(mode="mean", belief_position_error=0.0, belief_angle_error=0.0, intensity=2.0)
    run = lambda cfg: run_trials(shipped, toy, starts, cell, cfg, time_limit=0.6, batch=2,  # noqa: E731
                                 record_worlds=2, threads=1).trace["f_h"]
    carried, long, short = run(base), run(replace(base, window=50)), run(replace(base, window=1))
    np.testing.assert_allclose(long, carried, rtol=1e-4, atol=1e-4)  # 6 ticks in 0.6 s; float32 re-encoding
    assert np.abs(short - carried).max() > 1e-2
    with pytest.raises(ValueError, match="window"):
        SkillControllerConfig(window=0)


# ---------------------------------------------------------------- the fused arm loop
def test_sensor_frame_change_equals_wrench_to_sensor():
    """The plant's Warp frame change of the sensor (shared by both loops) is fdcc_batched's wrench_to_sensor; the
    two differ by rounding only (torch's cross product is FMA-contracted on AVX2 CPUs, the Warp one is not)."""
    g = torch.Generator().manual_seed(4)
    B = 64
    T = torch.eye(4, dtype=F64).repeat(B, 1, 1)
    T[:, :3, :3] = torch.linalg.qr(torch.randn(B, 3, 3, generator=g, dtype=F64))[0]
    T[:, :3, 3] = torch.randn(B, 3, generator=g, dtype=F64) * 0.5
    w = torch.randn(B, 6, generator=g, dtype=F64) * 10
    T_E_A = transform([0.01, -0.005, 0.10, math.pi, 0.0, 0.0])
    for T_E_S in (None, transform([0.0, 0.002, 0.03, 0.0, 0.0, 0.7])):
        out = torch.empty(B, 6, dtype=F64)
        wp.launch(sensor_wrench_kernel, dim=B, device="cpu",
                  inputs=[wp.mat44d(*T_E_A.numpy().ravel()), wp.mat44d(*(torch.eye(4, dtype=F64) if T_E_S is None
                                                                         else T_E_S).numpy().ravel()),
                          int(T_E_S is not None), wp.from_torch(w, dtype=wp.spatial_vectord),
                          wp.from_torch(T.contiguous(), dtype=wp.mat44d)],
                  outputs=[wp.from_torch(out, dtype=wp.spatial_vectord)])
        ref = wrench_to_sensor(w, (T @ T_E_A)[:, :3, 3], T, T_E_S)
        torch.testing.assert_close(out, ref, rtol=1e-13, atol=1e-13)


def _state(plant, ctl):
    s = plant.part_state()
    return {"x": s.x, "x_dot": s.x_dot, "status": s.status, "coupling_wrench": s.coupling_wrench,
            "contact_wrench": s.contact_wrench, "world_time": s.world_time, "servo_q": plant.servo.q,
            "servo_q_dot": plant.servo.q_dot, "q_set": plant.servo.q_set, "pending": plant.servo.pending,
            "fdcc_q": ctl.wrench.state.q, "fdcc_q_dot": ctl.wrench.state.q_dot, "fdcc_f_n": ctl.wrench.state.f_n,
            "fdcc_status": ctl.wrench.status, "sensor": plant.sensor.state, "f_h": ctl.f_h,
            "T_B_E": plant._kin[0], "twist_E": plant._kin[1], "time": torch.tensor([plant.time, plant.sim.time]),
            "next_reading": plant.measure().f}


@pytest.mark.parametrize("cell", [CellConfig(), CellConfig(T_E_S=(0.0, 0.002, 0.03, 0.0, 0.0, 0.7),
                                                           servo=ServoConfig(substeps=3, latency_cycles=2),
                                                           sensor=SensorConfig(cutoff_hz=math.inf, seed=3)),
                                  _ideal_cell()],
                         ids=["default", "sensor_frame_latency_2", "quiet_no_latency"])
def test_fused_arm_loop_equals_the_step_by_step_path(toy, shipped, cell):
    """ArmLoop.run(n) is n rounds of plant.step(ctl.step(plant.measure())) bit for bit: the same ticks, sensor
    noise, FDCC cycles, servos, contact and clocks, also across runs that stop mid-hold and step-by-step cycles in
    between; its last measurement is the step-by-step one."""
    B = 3
    starts = toy.sample_start_poses(B, torch.Generator().manual_seed(8))

    def make():
        plant = ArmHeldPlant(toy, cell, B, threads=2)
        ctl = SkillController(shipped, toy, plant, SkillControllerConfig(intensity=2.0))
        ctl.reset(plant.reset(starts))
        return plant, ctl

    (plant, ctl), (ref_plant, ref) = make(), make()
    loop = ArmLoop(plant, ctl)
    for n in (1, 49, 50, 7, 0, "step", 23, 70, "step"):
        if n == "step":
            plant.step(ctl.step(plant.measure()))
            ref_plant.step(ref.step(ref_plant.measure()))
            continue
        loop.run(n)
        for _ in range(n):
            m = ref_plant.measure()
            ref_plant.step(ref.step(m))
        if n:
            got = loop.measurement()
            for key in ("q", "q_dot", "f", "T_B_E", "twist_E"):
                expected = getattr(m, key) if key in ("q", "q_dot", "f") else ref_plant._kin[key == "twist_E"]
                assert torch.equal(getattr(got, key), expected), key
    assert ctl.cycle == ref.cycle == 202
    assert bool((plant.part_state().contacts > 0).any())  # the run reached contact
    state, expected = _state(plant, ctl), _state(ref_plant, ref)
    for key, value in expected.items():
        assert torch.equal(state[key], value), key
    assert loop.rejected.tolist() == [0] * B

