"""URDFs as arms ship them: a gripper branching off the hand, continuous joints, mimic joints,
``package://`` meshes, transmissions. Kinematics and virtual inertia still agree with pinocchio to 1e-12
(pinocchio's model with the held joints locked by ``buildReducedModel``)."""

import math

import numpy as np
import pinocchio as pin
import pytest
import torch

from fdcc_batched import URDFError, load_robot, parse_urdf
from fdcc_batched.control import FDCC, ControllerConfig

LIMIT = '<limit lower="-2.9" upper="2.9" velocity="2" effort="100"/>'
MESH = '<visual><geometry><mesh filename="package://acme_description/meshes/{0}.dae"/></geometry></visual>' \
       '<collision><geometry><mesh filename="package://acme_description/meshes/{0}.stl"/></geometry></collision>'


def link(name: str) -> str:
    return (f'<link name="{name}">{MESH.format(name)}<inertial><mass value="1.5"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')


def jnt(name, jtype, parent, child, xyz="0 0 0", rpy="0 0 0", axis="0 0 1", limit=LIMIT, extra=""):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}{extra}</joint>')


FINGER_LIMIT = '<limit lower="0" upper="0.04" velocity="0.2" effort="20"/>'
LINKS = ["base_link", "link1", "link2", "link3", "link4", "link5", "flange", "hand", "tool0",
         "finger_left", "finger_right", "finger_left_tip", "camera_mount", "camera"]
JOINTS = [
    jnt("j1", "revolute", "base_link", "link1", xyz="0 0 0.18"),
    jnt("j2", "continuous", "link1", "link2", xyz="0 0.12 0", rpy="0 1.5707963267948966 0", axis="0 1 0", limit=""),
    jnt("j3", "revolute", "link2", "link3", xyz="0 -0.1 0.61", axis="0 1 0"),
    jnt("j4", "continuous", "link3", "link4", xyz="0 0 0.57", rpy="0 1.5707963267948966 0", axis="0 1 0",
        limit='<limit effort="28" velocity="3.2"/>'),
    jnt("j5", "revolute", "link4", "link5", xyz="0 0.11 0", axis="0 0 1"),
    jnt("flange_joint", "fixed", "link5", "flange", xyz="0 0 0.1", rpy="0.3 0 0.2"),
    jnt("hand_joint", "fixed", "flange", "hand", xyz="0 0 0.05"),
    jnt("tool0_joint", "fixed", "hand", "tool0", xyz="0 0 0.1034", rpy="0 0 -0.7853981633974483"),
    jnt("finger_left_joint", "prismatic", "hand", "finger_left", xyz="0 0 0.0584", axis="0 1 0", limit=FINGER_LIMIT),
    jnt("finger_right_joint", "prismatic", "hand", "finger_right", xyz="0 0 0.0584", axis="0 -1 0", limit=FINGER_LIMIT,
        extra='<mimic joint="finger_left_joint" multiplier="1" offset="0"/>'),
    jnt("finger_left_tip_joint", "fixed", "finger_left", "finger_left_tip", xyz="0 0.01 0.045"),
    # a movable camera mount on the upper arm: off the path, held
    jnt("camera_pan", "continuous", "link2", "camera_mount", xyz="0.05 0 0.3", limit=""),
    jnt("camera_joint", "fixed", "camera_mount", "camera", xyz="0 0 0.02"),
]
TRANSMISSION = ('<transmission name="t1"><type>transmission_interface/SimpleTransmission</type>'
                '<joint name="j1"><hardwareInterface>PositionJointInterface</hardwareInterface></joint></transmission>'
                '<gazebo reference="link1"><material>Gazebo/Orange</material></gazebo>')


def arm_urdf(joints=JOINTS) -> str:
    return ('<?xml version="1.0"?><robot name="acme_arm">' + "".join(link(n) for n in LINKS) + "".join(joints)
            + TRANSMISSION + "</robot>")


@pytest.fixture
def urdf_path(tmp_path):
    p = tmp_path / "acme_arm.urdf"  # no meshes next to it: package:// must never be resolved
    p.write_text(arm_urdf())
    return p


def pin_q(model, robot, q):
    """pinocchio configuration (continuous joints as cos/sin) of our joint vector ``q`` ``(n,)``."""
    out = pin.neutral(model)
    for i, name in enumerate(robot.spec.joint_names):
        jid = model.getJointId(name)
        iq, nq = model.idx_qs[jid], model.nqs[jid]
        out[iq:iq + nq] = [math.cos(q[i]), math.sin(q[i])] if nq == 2 else [q[i]]
    return out


def reduced_pin_model(path, robot):
    """pinocchio's model of the URDF with every joint we hold locked at its held value."""
    full = pin.buildModelFromUrdf(str(path))
    qref = pin.neutral(full)
    lock = []
    for name, value in robot.spec.held.items():
        jid = full.getJointId(name)
        iq, nq = full.idx_qs[jid], full.nqs[jid]
        qref[iq:iq + nq] = [math.cos(value), math.sin(value)] if nq == 2 else [value]
        lock.append(jid)
    return pin.buildReducedModel(full, lock, qref)


@pytest.mark.parametrize("ee, hold, dof", [
    ("tool0", None, 5),
    ("tool0", {"finger_left_joint": 0.03, "camera_pan": 0.7}, 5),
    # the fingertip as end effector: its prismatic joint is on the path, held at 2 cm
    ("finger_left_tip", {"finger_left_joint": 0.02}, 5),
])
def test_shipped_style_urdf_matches_pinocchio(urdf_path, ee, hold, dof):
    robot = load_robot(urdf_path, ee_link=ee, hold=hold)
    assert robot.dof == dof
    assert robot.spec.joint_names == ("j1", "j2", "j3", "j4", "j5")
    assert robot.spec.continuous == (False, True, False, True, False)
    held = robot.spec.held
    assert set(held) == {"finger_left_joint", "finger_right_joint", "camera_pan"}
    assert held["finger_left_joint"] == (hold or {}).get("finger_left_joint", 0.0)
    assert held["finger_right_joint"] == held["finger_left_joint"]  # mimic, multiplier 1
    q = robot.sample_in_range(24, torch.Generator().manual_seed(0))
    q[:, 1] += 4.0  # continuous joints take any angle: beyond the sampling range, too
    T, J, H = robot.fk(q), robot.jacobian(q), robot.virtual_inertia(q, 10.0)
    model = reduced_pin_model(urdf_path, robot)
    assert model.nv == dof
    fid = model.getFrameId(ee)
    # the virtual model of eq. 5.1, set directly (as tests/test_fdcc_kinematics.py does)
    n = model.njoints - 1
    for i in range(1, n):
        model.inertias[i] = pin.Inertia(1.0 / 10.0, np.zeros(3), np.eye(3) / 10.0)
    assert model.frames[fid].parentJoint == n
    model.inertias[n] = pin.Inertia(1.0, model.frames[fid].placement.translation, np.eye(3))
    data = model.createData()
    for b in range(q.shape[0]):
        qp = pin_q(model, robot, q[b].numpy())
        pin.framesForwardKinematics(model, data, qp)
        np.testing.assert_allclose(T[b].numpy(), data.oMf[fid].homogeneous, atol=1e-12, rtol=0)
        Jp = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[b].numpy(), Jp, atol=1e-12, rtol=0)
        Hp = pin.crba(model, data, qp)
        Hp = np.triu(Hp) + np.triu(Hp, 1).T
        np.testing.assert_allclose(H[b].numpy(), Hp, atol=1e-12, rtol=0)


def test_held_value_moves_a_branch_only(urdf_path):
    """Holding the fingers elsewhere leaves the tool pose unchanged (they are off its path)."""
    a = load_robot(urdf_path, ee_link="tool0")
    b = load_robot(urdf_path, ee_link="tool0", hold={"finger_left_joint": 0.04})
    q = a.sample_in_range(8, torch.Generator().manual_seed(1))
    assert torch.equal(a.fk(q), b.fk(q))
    tip0 = load_robot(urdf_path, ee_link="finger_left_tip", hold={"finger_left_joint": 0.0}).fk(q)
    tip4 = load_robot(urdf_path, ee_link="finger_left_tip", hold={"finger_left_joint": 0.04}).fk(q)
    np.testing.assert_allclose((tip4 - tip0)[:, :3, 3].norm(dim=1).numpy(), 0.04, atol=1e-12)


def test_continuous_joints_are_unlimited_and_sampled_in_the_configured_range(urdf_path):
    robot = load_robot(urdf_path, ee_link="tool0", continuous_range=(-0.5, 0.25))
    assert math.isinf(robot.spec.lower[1]) and math.isinf(robot.spec.upper[3])
    q = robot.sample_in_range(4000, torch.Generator().manual_seed(2))
    for i in (1, 3):
        assert -0.5 <= q[:, i].min() < -0.45 and 0.2 < q[:, i].max() <= 0.25
    assert q[:, 0].min() < -2.5 and q[:, 0].max() > 2.5  # revolute: within its limits ±2.9
    assert q[:, 0].abs().max() <= 2.9
    with pytest.raises(URDFError, match="continuous_range"):
        load_robot(urdf_path, ee_link="tool0", continuous_range=(1.0, -1.0))


def test_fdcc_controls_a_robot_with_continuous_joints(urdf_path):
    """Infinite limits flow through the controller (clamps, limit checks) of both implementations."""
    robot = load_robot(urdf_path, ee_link="tool0")
    q0 = torch.tensor([[0.1, 7.0, 0.3, -9.0, 0.2]], dtype=torch.float64)  # far beyond ±pi on the continuous ones
    outs = []
    for fused in (True, False):
        ctrl = FDCC(robot, ControllerConfig(), fused=fused)
        st = ctrl.initial_state(q0)
        x_d = ctrl.pose(q0)
        x_d[:, 0] += 0.01
        z6 = torch.zeros(1, 6, dtype=torch.float64)
        out = ctrl.step(st, x_d, z6, z6, q0, torch.zeros_like(q0), z6)
        assert int(out.status[0]) == 0
        assert torch.isfinite(out.q).all()
        outs.append(out.q)
    torch.testing.assert_close(outs[0], outs[1], atol=1e-9, rtol=0)


@pytest.mark.parametrize("where, bad, match", [
    ('xyz="0 0 0.18"', 'xyz="0 0 nan"', r"joint 'j1' origin xyz: expected 3 finite numbers, got '0 0 nan'"),
    ('rpy="0 1.5707963267948966 0"', 'rpy="0 inf 0"', r"joint 'j2' origin rpy: .*finite"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="nan 0 1"/>', r"joint 'j1' axis: expected 3 finite numbers"),
    ('lower="-2.9"', 'lower="nan"', r"limit lower='nan': expected a number, got NaN"),
    ('lower="-2.9"', 'lower="-inf"', r"revolute joint 'j1' needs finite limits.*continuous"),
    ('velocity="2"', 'velocity="-2"', r"joint 'j1': limit velocity must be >= 0"),
    ('type="continuous"', 'type="revolutee"', r"unknown type 'revolutee'"),
])
def test_non_finite_and_malformed_numbers_name_the_element(where, bad, match):
    text = arm_urdf().replace(where, bad, 1)
    assert text != arm_urdf()
    with pytest.raises(URDFError, match=match):
        parse_urdf(text, ee_link="tool0")


def test_mimic_on_the_path_is_refused_clearly():
    joints = list(JOINTS)
    joints[2] = jnt("j3", "revolute", "link2", "link3", xyz="0 -0.1 0.61", axis="0 1 0",
                    extra='<mimic joint="j2" multiplier="2"/>')
    with pytest.raises(URDFError, match=r"joint 'j3' on the path to 'tool0' mimics 'j2'.*hold"):
        parse_urdf(arm_urdf(joints), ee_link="tool0")
    # held at a value, it is accepted: 4 controlled joints
    assert parse_urdf(arm_urdf(joints), ee_link="tool0", hold={"j3": 0.2}).dof == 4


def test_prismatic_on_the_path_needs_a_hold_and_hold_names_are_checked(urdf_path):
    with pytest.raises(URDFError, match=r"'finger_left_joint' on the path .* type 'prismatic'.*hold="):
        load_robot(urdf_path, ee_link="finger_left_tip")
    with pytest.raises(URDFError, match=r"hold names joints \['nope'\]"):
        load_robot(urdf_path, ee_link="tool0", hold={"nope": 0.0})
    with pytest.raises(URDFError, match=r"hold\['j1'\] must be finite"):
        load_robot(urdf_path, ee_link="tool0", hold={"j1": float("nan")})


def test_several_leaves_still_ask_for_the_end_effector(urdf_path):
    with pytest.raises(URDFError, match="several leaf links"):
        load_robot(urdf_path)
