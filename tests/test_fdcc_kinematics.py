"""Kinematics and virtual inertia of fdcc_batched against pinocchio, plus URDF / input validation."""

import numpy as np
import pinocchio as pin
import pytest
import torch

from fdcc_batched import SHIPPED_ROBOTS, URDFError, load_robot, parse_urdf
from fdcc_batched.robot import ROBOT_DIR

ROBOTS = list(SHIPPED_ROBOTS)  # ur10, lwa4p, kr16_2 and the 7-DoF panda


def random_q(robot, batch, seed):
    return robot.sample_configurations(batch, torch.Generator().manual_seed(seed))


def pin_virtual_model(robot, gamma):
    """pinocchio model of the same URDF with the virtual inertias of eq. 5.1 set directly."""
    model = pin.buildModelFromUrdf(robot.spec.source)
    fid = model.getFrameId(robot.spec.ee_link)
    n = model.njoints - 1
    assert model.frames[fid].parentJoint == n
    for i in range(1, n):
        model.inertias[i] = pin.Inertia(1.0 / gamma, np.zeros(3), np.eye(3) / gamma)
    model.inertias[n] = pin.Inertia(1.0, model.frames[fid].placement.translation, np.eye(3))
    return model, fid


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_and_jacobian_match_pinocchio(name):
    robot = load_robot(name)
    q = random_q(robot, 32, 0)
    T, J = robot.fk(q), robot.jacobian(q)
    model, fid = pin_virtual_model(robot, 1.0)
    data = model.createData()
    for b in range(q.shape[0]):
        qb = q[b].numpy()
        pin.framesForwardKinematics(model, data, qb)
        np.testing.assert_allclose(T[b].numpy(), data.oMf[fid].homogeneous, atol=1e-12, rtol=0)
        Jp = pin.computeFrameJacobian(model, data, qb, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[b].numpy(), Jp, atol=1e-12, rtol=0)


def test_pytorch_kinematics_own_loader_is_not_float64_exact():
    """The reason for fdcc_batched.pk_chain: pk's URDF loader rounds origins to float32."""
    import pytorch_kinematics as pk

    robot = load_robot("ur10")
    ref = pk.build_serial_chain_from_urdf(open(robot.spec.source).read(), "tool0")
    ref = ref.to(dtype=torch.float64)
    q = random_q(robot, 16, 1)
    err = (ref.forward_kinematics(q).get_matrix() - robot.fk(q)).abs().max().item()
    assert err > 1e-9


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("gamma", [1.0, 10.0, 100.0, 1000.0])
def test_virtual_inertia_matches_pinocchio_crba(name, gamma):
    robot = load_robot(name)
    q = random_q(robot, 16, 2)
    H = robot.virtual_inertia(q, gamma)
    model, _ = pin_virtual_model(robot, gamma)
    data = model.createData()
    for b in range(q.shape[0]):
        Hp = pin.crba(model, data, q[b].numpy())
        Hp = np.triu(Hp) + np.triu(Hp, 1).T  # pinocchio fills the upper triangle only
        np.testing.assert_allclose(H[b].numpy(), Hp, atol=1e-12, rtol=0)


@pytest.mark.parametrize("name", ROBOTS)
def test_virtual_inertia_is_spd(name):
    robot = load_robot(name)
    H = robot.virtual_inertia(random_q(robot, 256, 3), 1000.0)
    assert torch.equal(H, H.transpose(-1, -2))
    assert torch.linalg.eigvalsh(H).min() > 0


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_batched_equals_looped(name):
    robot = load_robot(name)
    q = random_q(robot, 8, 4)
    f = torch.randn(8, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(5))
    batched = (robot.fk(q), robot.jacobian(q), robot.virtual_inertia(q, 10.0), robot.forward_dynamics(q, f, 10.0))
    for b in range(8):
        single = (robot.fk(q[b:b + 1]), robot.jacobian(q[b:b + 1]), robot.virtual_inertia(q[b:b + 1], 10.0),
                  robot.forward_dynamics(q[b:b + 1], f[b:b + 1], 10.0))
        for x, y in zip(batched, single):
            torch.testing.assert_close(x[b:b + 1], y, atol=1e-13, rtol=0)


def test_forward_dynamics_solves_h_qdd_equals_jt_f_and_is_differentiable():
    robot = load_robot("kr16_2")
    q = random_q(robot, 4, 6).requires_grad_(True)
    f = torch.randn(4, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(7), requires_grad=True)
    qdd = robot.forward_dynamics(q, f, 10.0)
    H, J = robot.virtual_inertia(q, 10.0), robot.jacobian(q)
    torch.testing.assert_close(H @ qdd[..., None], J.transpose(-1, -2) @ f[..., None], atol=1e-12, rtol=0)
    assert torch.autograd.gradcheck(lambda f_: robot.forward_dynamics(q.detach(), f_, 10.0), (f,))
    assert torch.autograd.gradcheck(lambda q_: robot.forward_dynamics(q_, f.detach(), 10.0), (q,), atol=1e-6)


def test_shipped_tool_positions_at_zero():
    expected = {"ur10": (1.1843, 0.256141, 0.0116), "kr16_2": (1.768, 0.0, 0.64), "lwa4p": (0.0, 0.005263, 0.655)}
    for name, xyz in expected.items():
        robot = load_robot(name)
        T = robot.fk(torch.zeros(1, robot.dof, dtype=torch.float64))
        # 2e-6: the LWA4P source rounds pi to 3.14159 / 1.5708, which tilts its wrist slightly
        np.testing.assert_allclose(T[0, :3, 3].numpy(), xyz, atol=2e-6)


def test_load_by_path_and_end_link():
    robot = load_robot(ROBOT_DIR / "ur10.urdf", ee_link="wrist_3_link")
    assert robot.dof == 6 and robot.spec.ee_link == "wrist_3_link"
    assert robot.spec.base_link == "base_link"


# ---------------------------------------------------------------- validation

HEAD = '<robot name="t"><link name="a"/><link name="b"/><link name="c"/>'


def joint(name, parent, child, jtype="revolute", limit='<limit lower="-1" upper="1" velocity="1" effort="1"/>'):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
            f'<axis xyz="0 0 1"/>{limit}</joint>')


def test_valid_minimal_chain():
    spec = parse_urdf(HEAD + joint("j1", "a", "b") + joint("j2", "b", "c") + "</robot>")
    assert spec.dof == 2 and spec.ee_link == "c"


@pytest.mark.parametrize("text, match", [
    ("<robot", "not valid XML"),
    (HEAD + joint("j1", "a", "b") + joint("j2", "a", "c") + "</robot>", "several leaf links"),
    (HEAD + joint("j1", "a", "b") + joint("j2", "c", "b") + "</robot>", "two parent joints"),
    (HEAD + joint("j1", "a", "b", limit="") + joint("j2", "b", "c") + "</robot>", "lacks <limit"),
    (HEAD + joint("j1", "a", "b", jtype="prismatic") + joint("j2", "b", "c") + "</robot>", "type 'prismatic'"),
    (HEAD + joint("j1", "a", "b", jtype="floating") + joint("j2", "b", "c") + "</robot>", "type 'floating'"),
    (HEAD + joint("j1", "a", "b") + joint("j2", "b", "x") + "</robot>", "undefined link 'x'"),
])
def test_bad_urdf_errors(text, match):
    with pytest.raises(URDFError, match=match):
        parse_urdf(text)


def test_branch_with_movable_joint_is_held():
    """A movable joint off the path (a gripper finger) is held at 0 and reported (tests/test_urdf_real_world.py)."""
    text = HEAD + '<link name="d"/>' + joint("j1", "a", "b") + joint("j2", "b", "c") + joint("j3", "b", "d") + "</robot>"
    spec = parse_urdf(text, ee_link="c")
    assert spec.joint_names == ("j1", "j2") and spec.held == {"j3": 0.0}


def test_unknown_end_effector_and_robot():
    with pytest.raises(URDFError, match="unknown end-effector link 'nope'"):
        load_robot("ur10", ee_link="nope")
    with pytest.raises(ValueError, match="unknown robot 'ur11'"):
        load_robot("ur11")
    with pytest.raises(FileNotFoundError):
        load_robot("/nonexistent/robot.urdf")


def test_bad_q_errors():
    robot = load_robot("ur10")
    with pytest.raises(ValueError, match=r"shape \(B, 6\).*got \(6,\)"):
        robot.fk(torch.zeros(6, dtype=torch.float64))
    with pytest.raises(ValueError, match=r"got \(2, 7\)"):
        robot.jacobian(torch.zeros(2, 7, dtype=torch.float64))
    with pytest.raises(TypeError, match="dtype torch.float64"):
        robot.fk(torch.zeros(2, 6, dtype=torch.float32))
    with pytest.raises(ValueError, match="NaN"):
        robot.fk(torch.full((2, 6), float("nan"), dtype=torch.float64))
    with pytest.raises(ValueError, match=r"\(2, 6\)"):
        robot.forward_dynamics(torch.zeros(2, 6, dtype=torch.float64), torch.zeros(3, 6, dtype=torch.float64), 1.0)
    with pytest.raises(ValueError, match="gamma must be a positive"):
        robot.virtual_inertia(torch.zeros(2, 6, dtype=torch.float64), 0.0)
