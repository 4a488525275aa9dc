"""cartesian_controllers (FZI's ROS 2 controllers, the thesis author's public FDCC) as a configuration of our FDCC.

``_reference_update`` is a direct, line-by-line numpy transcription of one ``update()`` of the reference's
``CartesianComplianceController`` / ``CartesianForceController`` / ``CartesianMotionController`` with its
``ForwardDynamicsSolver`` (branch ``ros2``), on our kinematics: ``synchronizeJointPositions``, then per internal
iteration ``computeMotionError`` (clamped axis-angle error against the pose of the last simulated step),
``displayInBaseLink`` of the stiffness, ``computeForceError``, the ``SpatialPDController``, ``buildGenericModel`` +
``JntToMass`` (here as the sum over segments of ``J_c^T m J_c + J_w^T I J_w``, independent of our CRBA), the
forward-Euler step with the 0.9 velocity decay and ``applyJointLimits``. One cycle of the presets must match it to
1e-9 in both the fused kernel and the torch path.
"""

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from assembly_common.pose import pose_from_matrix
from fdcc_batched import LinkMassModel, load_robot, virtual_body_inertias
from fdcc_batched.control import (FDCC, ControllerConfig, ControllerState, reference_compliance_control,
                                  reference_force_control, reference_motion_control)

F64 = torch.float64
INTERNAL_PERIOD = 0.02  # the reference's fixed internal "simulation time" per iteration
T_E_S = ((0.0, -1.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.01), (0.0, 0.0, 1.0, -0.04), (0.0, 0.0, 0.0, 1.0))


def _segments(spec, link_mass):
    """``buildGenericModel``: ``(joints moving it, mass, centre of mass index)`` per KDL segment with inertia.

    Moving segments get ``link_mass`` at their frame origin and ``1e-6`` rotational inertia, fixed ones none, and
    the chain's last segment (the end-effector link) 1 kg and 1 kg m² at its origin.
    """
    n = spec.dof
    segs = [{"moved_by": i + 1, "frame": i, "m": link_mass, "ip": 1e-6} for i in range(n)]
    if spec.ee_link != spec.link_names[-1]:
        segs.append({"moved_by": n, "frame": "ee", "m": 0.0, "ip": 0.0})  # fixed segment ending at the EE link
    segs[-1].update(m=1.0, ip=1.0)
    return segs


def _mass_matrix(kin, b, segs):
    """``JntToMass``: ``H = sum_s m_s J_v,s^T J_v,s + ip_s J_w,s^T J_w,s`` (isotropic inertias)."""
    z, p = kin.z[b].numpy(), kin.p[b].numpy()
    n = z.shape[0]
    H = np.zeros((n, n))
    for s in segs:
        c = kin.T_B_E[b, :3, 3].numpy() if s["frame"] == "ee" else p[s["frame"]]
        Jv, Jw = np.zeros((3, n)), np.zeros((3, n))
        for j in range(s["moved_by"]):
            Jv[:, j] = np.cross(z[j], c - p[j])
            Jw[:, j] = z[j]
        H += s["m"] * Jv.T @ Jv + s["ip"] * Jw.T @ Jw
    return H


def _reference_update(robot, kind, prm, q_meas, q_sim, qd_sim, last_error, target, ft_wrench, target_wrench):
    """One ``update()`` of the reference controller ``kind`` for one robot (numpy ``(n,)`` / ``(6,)`` arrays).

    Args:
        q_sim / qd_sim: the internal model's positions and velocities after the previous cycle.
        last_error: the PD controllers' ``m_last_p_error`` (the previous net force).
        target: ``(4, 4)`` target frame in the base frame.
        ft_wrench: the sensor topic's wrench in the sensor link (the wrench acting on the sensor).
        target_wrench: the target wrench, in the end-effector link if ``prm["hand_frame_control"]`` (the reference's
            default), else in the base link.

    Returns:
        ``(positions, velocities, net force)`` after the cycle.
    """
    def fk(q):
        return robot.kinematics(torch.as_tensor(q, dtype=F64)[None])

    segs = _segments(robot.spec, prm["link_mass"])
    lower, upper = robot.lower.numpy(), robot.upper.numpy()
    continuous = np.array(robot.spec.continuous, dtype=bool)
    end_effector_pose = fk(q_sim).T_B_E[0].numpy()  # IKSolver::m_end_effector_pose of the last simulated step
    positions = q_meas.copy()  # synchronizeJointPositions: positions only, velocities stay the model's
    last_positions, last_velocities = q_meas.copy(), qd_sim.copy()
    last_p_error = last_error.copy()
    net = None
    for _ in range(prm["iterations"]):
        kin = fk(positions)
        T_B_E = kin.T_B_E[0].numpy()
        R_B_E = T_B_E[:3, :3]
        net = np.zeros(6)
        if kind in ("compliance", "motion"):
            # computeMotionError
            R_err = target[:3, :3] @ end_effector_pose[:3, :3].T
            p_err = target[:3, 3] - end_effector_pose[:3, 3]
            rotvec = Rotation.from_matrix(R_err).as_rotvec()
            angle = np.linalg.norm(rotvec)
            axis = rotvec / angle if angle > 0 else np.zeros(3)
            distance = np.linalg.norm(p_err)
            direction = p_err / distance if distance > 0 else np.zeros(3)
            error = np.concatenate([direction * min(distance, 1.0), axis * min(angle, 1.0)])
            if kind == "motion":
                net = error
            else:
                # displayInBaseLink(m_stiffness, compliance_ref_link = end_effector_link)
                K = np.zeros((6, 6))
                K[:3, :3] = R_B_E @ np.diag(prm["stiffness"][:3]) @ R_B_E.T
                K[3:, 3:] = R_B_E @ np.diag(prm["stiffness"][3:]) @ R_B_E.T
                net = K @ error
        if kind in ("compliance", "force"):
            # ftSensorWrenchCallback: KDL Frame * Wrench from the sensor link into the compliance/EE link ...
            R_ES, p_ES = np.asarray(T_E_S)[:3, :3], np.asarray(T_E_S)[:3, 3]
            force = R_ES @ ft_wrench[:3]
            torque = R_ES @ ft_wrench[3:] + np.cross(p_ES, force)
            # ... computeForceError: both rotated into the base link, target wrench from the hand frame
            net = net + np.concatenate([R_B_E @ force, R_B_E @ torque])
            if prm["hand_frame_control"]:
                net = net + np.concatenate([R_B_E @ target_wrench[:3], R_B_E @ target_wrench[3:]])
            else:
                net = net + target_wrench
        # SpatialPDController, then error_scale
        cartesian_input = prm["error_scale"] * (prm["p"] * net + prm["d"] * (net - last_p_error) / INTERNAL_PERIOD)
        last_p_error = net
        # ForwardDynamicsSolver::getJointControlCmds
        H = _mass_matrix(kin, 0, segs)
        J = kin.J[0].numpy()
        accelerations = np.linalg.inv(H) @ J.T @ cartesian_input
        positions = last_positions + last_velocities * INTERNAL_PERIOD
        velocities = (last_velocities + accelerations * INTERNAL_PERIOD) * 0.9
        positions = np.where(continuous, positions, np.clip(positions, lower, upper))  # applyJointLimits
        last_positions, last_velocities = positions.copy(), velocities.copy()
        end_effector_pose = fk(positions).T_B_E[0].numpy()  # updateKinematics
    return positions, last_velocities, net


def _case(robot, kind, B, seed):
    """Random reference parameters, internal states and inputs; a quarter of the robots push into a limit."""
    g = np.random.default_rng(seed)
    n = robot.dof
    iterations = {"compliance": 3, "force": 1, "motion": 10}[kind]
    # our f^d is in base axes: a hand-frame target wrench equals it only while the model has not moved yet
    prm = {"iterations": iterations, "hand_frame_control": iterations == 1, "link_mass": float(g.uniform(0.05, 0.5)),
           "error_scale": float(g.uniform(0.3, 1.0)),
           "p": np.concatenate([g.uniform(0.02, 0.1, 3), g.uniform(0.5, 2.0, 3)]),
           "d": np.concatenate([g.uniform(0.0, 0.01, 3), g.uniform(0.0, 0.05, 3)]),
           "stiffness": np.concatenate([g.uniform(100, 1000, 3), g.uniform(5, 50, 3)])}  # anisotropic: frame matters
    lo = np.maximum(robot.lower.numpy(), -2.5) + 0.3
    hi = np.minimum(robot.upper.numpy(), 2.5) - 0.3
    q_meas = g.uniform(lo, hi, (B, n))
    q_sim = q_meas + g.normal(0, 0.01, (B, n))  # the arm lags its last command
    qd_sim = g.normal(0, 0.3, (B, n))
    q_meas[: B // 4] = robot.lower.numpy() + 1e-3
    q_sim[: B // 4] = q_meas[: B // 4]
    qd_sim[: B // 4] = -np.abs(qd_sim[: B // 4]) - 0.2
    last_error = g.normal(0, 2.0, (B, 6))
    q_target = torch.as_tensor(q_meas + g.normal(0, 0.4, (B, n)), dtype=F64)
    targets = robot.fk(q_target).numpy()
    targets[B // 2:, :3, 3] += g.normal(0, 1.0, (B - B // 2, 3))  # many beyond the 1 m / 1 rad clamp
    ft = g.normal(0, 5.0, (B, 6))
    tw = g.normal(0, 5.0, (B, 6))
    return prm, q_meas, q_sim, qd_sim, last_error, targets, ft, tw


def _preset(kind, prm):
    kw = dict(p=tuple(prm["p"]), d=tuple(prm["d"]), error_scale=prm["error_scale"], link_mass=prm["link_mass"])
    if kind == "compliance":
        return reference_compliance_control(stiffness=tuple(prm["stiffness"]), iterations=prm["iterations"],
                                            T_E_S=T_E_S, **kw)
    if kind == "force":
        return reference_force_control(T_E_S=T_E_S, **kw)
    return reference_motion_control(iterations=prm["iterations"], **kw)


CASES = [("ur10", None, "compliance"), ("kr16_2", None, "compliance"), ("ur10", "wrist_3_link", "compliance"),
         ("ur10", None, "force"), ("kr16_2", None, "force"), ("ur10", None, "motion"), ("kr16_2", None, "motion")]


@pytest.mark.parametrize("name,ee_link,kind", CASES)
def test_one_cycle_matches_a_port_of_the_reference(name, ee_link, kind):
    robot = load_robot(name, ee_link=ee_link)
    B = 12
    prm, q_meas, q_sim, qd_sim, last_error, targets, ft, tw = _case(robot, kind, B, seed=len(name) * 31 + len(kind))
    want = [_reference_update(robot, kind, prm, q_meas[b], q_sim[b], qd_sim[b], last_error[b], targets[b], ft[b],
                              tw[b]) for b in range(B)]
    t = lambda a: torch.as_tensor(a, dtype=F64)  # noqa: E731
    q_m = t(q_meas)
    R_B_E = robot.fk(q_m)[:, :3, :3]
    # our inputs: f^d in base axes, f the wrench the EE exerts (the reference adds the wrench on the sensor, -f)
    f_d = t(tw)
    if prm["hand_frame_control"]:
        f_d = torch.cat([R_B_E @ t(tw[:, :3, None]), R_B_E @ t(tw[:, 3:, None])], dim=1)[..., 0]
    x_d = pose_from_matrix(t(targets))
    state = ControllerState(q=t(q_sim), q_dot=t(qd_sim), f_n=t(last_error), status=torch.zeros(B, dtype=torch.int8))
    cfg = _preset(kind, prm)
    for fused in (True, False):
        ctrl = FDCC(robot, cfg, fused=fused)
        # the measured joint velocity must not matter: the reference never reads it
        out = ctrl.step(state, x_d, torch.zeros(B, 6, dtype=F64), f_d, q_m, t(np.full(q_meas.shape, 7.0)), -t(ft))
        assert bool((out.status == 0).all())
        for i, what in enumerate(("q", "q_dot", "f_n")):
            got = getattr(out, what).numpy()
            ref = np.stack([w[i] for w in want])
            diff = float(np.abs(got - ref).max())
            assert diff <= 1e-9, f"{name}/{kind} fused={fused}: {what} differs by {diff:.2e}"
    q_new = np.stack([w[0] for w in want])
    qd_new = np.stack([w[1] for w in want])
    at_limit = np.isclose(q_new, robot.lower.numpy(), rtol=0, atol=1e-15)
    assert at_limit[: B // 4].any()  # the clamp was exercised ...
    assert (np.abs(qd_new[at_limit]) > 0).all()  # ... and the velocity into the limit was kept
    if kind != "force":
        err = np.linalg.norm(targets[:, :3, 3] - robot.fk(t(q_sim))[:, :3, 3].numpy(), axis=-1)
        assert (err > 1.0).any()  # the 1 m clamp was exercised


def test_link_mass_model_bodies():
    """The end-effector mass joins the last link where E is its fixed child; replaces it where E is that link."""
    kr16 = load_robot("kr16_2")
    b = virtual_body_inertias(kr16.spec, LinkMassModel(link_mass=0.2))
    p_E = kr16.spec.T_n_E[:3, 3]
    assert np.allclose(b.mass, [0.2] * 5 + [1.2])
    assert np.allclose(b.com[-1], p_E / 1.2) and np.allclose(b.com[:-1], 0)
    # about the link origin the combined body has 1e-6 + 1 (isotropic) plus the EE mass's parallel-axis term
    c = b.com[-1]
    I_origin = b.inertia[-1] + 1.2 * (c @ c * np.eye(3) - np.outer(c, c))
    assert np.allclose(I_origin, (1 + 1e-6) * np.eye(3) + (p_E @ p_E * np.eye(3) - np.outer(p_E, p_E)))
    wrist = virtual_body_inertias(load_robot("ur10", ee_link="wrist_3_link").spec, LinkMassModel())
    assert np.allclose(wrist.mass, [0.1] * 5 + [1.0]) and np.allclose(wrist.inertia[-1], np.eye(3))
    with pytest.raises(ValueError, match="link_mass"):
        LinkMassModel(link_mass=0.0)


def test_reference_options_validate_and_presets_run_fused():
    ur10 = load_robot("ur10")
    assert FDCC(ur10, reference_compliance_control()).fused
    cfg = reference_compliance_control()
    assert cfg.K_P == (0.025,) * 3 + (0.75,) * 3 and cfg.K_D == (0.0025,) * 3 + (0.0,) * 3  # error_scale 0.5 x p, d
    with pytest.raises(ValueError, match="velocity_decay"):
        ControllerConfig(integration="instantaneous", velocity_decay=0.9)
    with pytest.raises(ValueError, match="velocity_decay"):
        ControllerConfig(integration="explicit", velocity_decay=1.5)
    with pytest.raises(ValueError, match="virtual_model"):
        ControllerConfig(virtual_model="kdl")
    with pytest.raises(ValueError, match="link_inertia"):
        ControllerConfig(link_inertia=0.0)
    with pytest.raises(ValueError, match="max_rotation_error"):
        ControllerConfig(max_rotation_error=0.0)
    with pytest.raises(ValueError, match="stiffness_frame"):
        ControllerConfig(stiffness_frame="tool")
    with pytest.raises(ValueError, match="error_scale"):
        reference_compliance_control(error_scale=-1.0)
    assert math.isinf(ControllerConfig().max_position_error)


def test_decay_brakes_the_virtual_model_without_input():
    """With no net force the reference's model coasts with its velocity shrinking by 0.9 per step, while the
    thesis' accumulating scheme (Table 4.3) keeps it: the 'exponential slow-down without input'."""
    robot = load_robot("ur10")
    q0 = torch.tensor([[0.3, -1.2, 1.6, -1.9, -1.5, 0.2]], dtype=F64)
    qd0 = torch.tensor([[0.2, -0.1, 0.1, 0.05, -0.3, 0.4]], dtype=F64)
    z = torch.zeros(1, 6, dtype=F64)
    for decay in (0.9, 1.0):
        cfg = ControllerConfig(K=0.0, net_force="force", integration="explicit", velocity_decay=decay, dt=0.02,
                               feedback="virtual", virtual_model="link_mass")
        ctrl = FDCC(robot, cfg)
        state = ControllerState(q=q0, q_dot=qd0, f_n=z, status=torch.zeros(1, dtype=torch.int8))
        q_expected = q0.clone()
        for k in range(5):
            out = ctrl.step(state, ctrl.pose(q0), z, z, q0, qd0, z)
            q_expected = q_expected + decay ** k * qd0 * 0.02  # forward Euler moves by the previous velocity
            assert torch.allclose(out.q_dot, decay ** (k + 1) * qd0, rtol=0, atol=1e-15)
            assert torch.allclose(out.q, q_expected, rtol=0, atol=1e-14)
            state = out.state


def test_settling_times_and_the_matched_thesis_gains():
    from omegaconf import OmegaConf

    from fdcc_batched.experiments.reference_comparison import ideal_rates, settling_times

    t = np.arange(5) * 0.1
    pos = np.array([[1.0, 1.0, 1.0], [0.5, 1e-4, 1.0], [2e-3, 1e-4, 1.0], [1e-4, 5e-3, 1.0], [1e-4, 1e-4, 1.0]])
    rot = np.zeros_like(pos)
    rot[4, 0] = 0.5  # settled in position, not in rotation at the end
    ts = settling_times(pos, rot, t, 1e-3, 1e-2)
    assert np.isinf(ts[0]) and ts[1] == pytest.approx(0.4) and np.isinf(ts[2])
    # the config's "thesis" variants take their K_P / D from the reference gains' nominal rates (docs/fdcc.md)
    yaml = Path(__file__).resolve().parents[1] / "configs" / "control" / "compare_reference.yaml"
    variants = OmegaConf.to_container(OmegaConf.load(yaml).variants)
    ref = reference_compliance_control()
    changes = {v["name"]: v["changes"] for v in variants}
    for i in (0, 3):
        r = ideal_rates(ref.K_P[i], ref.K[i], ref.K_D[i], ref.dt, ref.velocity_decay)
        assert changes["thesis 4.2, matched K_P"]["K_P"][i] == pytest.approx(r["K_P_instantaneous"], rel=2e-3)
        beta = -math.log(ref.velocity_decay) / ref.dt + ref.K_D[i] * ref.K[i]
        assert changes["thesis 4.3, virtual q_dot"]["D"][i] * ref.K_P[i] == pytest.approx(beta, rel=2e-3)
    assert ideal_rates(0.025, 500.0, 0.0025, 0.02, 0.9)["zeta"] == pytest.approx(0.9218, abs=1e-4)


@pytest.mark.long
def test_compare_script_smoke(tmp_path):
    """The script runs; with measured q_dot the reference's forward Euler never starts moving (a finding of
    docs/fdcc.md), while the reference preset does."""
    import json
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    variants = "[{name:reference,changes:{}},{name:measured,changes:{feedback:measured}}]"
    proc = subprocess.run([sys.executable, str(root / "scripts" / "compare_fdcc_reference.py"), "smoke=true",
                           "starts=4", "robots=[ur10]", f"variants={variants}", "bootstrap=50",
                           f"hydra.run.dir={tmp_path}"], cwd=root, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads((tmp_path / "results.json").read_text())["robots"]["ur10"]
    for name in ("compare_reference.png", "settling.csv"):
        assert (tmp_path / name).stat().st_size > 0
    start = res["initial_position_error_m"]["median"]
    assert res["variants"]["measured"]["peak_joint_speed_rad_s"]["p97_5"] == 0.0
    assert res["variants"]["measured"]["final_position_error_m"]["median"] == pytest.approx(start, rel=1e-9)
    assert res["variants"]["reference"]["final_position_error_m"]["median"] < 0.5 * start
