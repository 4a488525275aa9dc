"""The fused Warp FD path against the pytorch-kinematics reference path."""

import pytest
import torch

from fdcc_batched import VirtualModel, load_robot
from fdcc_batched.fused import FusedFD


@pytest.mark.parametrize("name", ["ur10", "lwa4p", "kr16_2", "panda"])
def test_fused_joint_acceleration_equals_reference(name):
    robot = load_robot(name)
    g = torch.Generator().manual_seed(0)
    q = robot.sample_configurations(512, g)
    f = torch.randn(512, 6, dtype=torch.float64, generator=g)
    for gamma in (1.0, 1000.0):
        fused = FusedFD(robot, VirtualModel(gamma)).joint_acceleration(q, f)
        ref = robot.forward_dynamics(q, f, gamma)
        # relative to the size of q_ddot: near-singular samples make H^-1 J^T f large
        assert ((fused - ref).abs() / (1.0 + ref.abs())).max().item() <= 1e-10


@pytest.mark.parametrize("name", ["ur10", "kr16_2"])
def test_fused_kinematics_and_inertia_equal_reference(name):
    robot = load_robot(name)
    q = robot.sample_configurations(256, torch.Generator().manual_seed(1))
    T, J, H = FusedFD(robot, VirtualModel(10.0)).kinematics_and_inertia(q)
    torch.testing.assert_close(T, robot.fk(q), atol=1e-12, rtol=0)
    torch.testing.assert_close(J, robot.jacobian(q), atol=1e-12, rtol=0)
    torch.testing.assert_close(H, robot.virtual_inertia(q, 10.0), atol=1e-12, rtol=0)


def test_fused_errors():
    robot = load_robot("ur10")
    fused = FusedFD(robot, VirtualModel(1.0))
    q = torch.zeros(4, 6, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"shape \(4, 6\)"):
        fused.joint_acceleration(q, torch.zeros(4, 3, dtype=torch.float64))
    with pytest.raises(TypeError, match="dtype torch.float64"):
        fused.joint_acceleration(q.float(), torch.zeros(4, 6))
    with pytest.raises(ValueError, match="out must be"):
        fused.joint_acceleration(q, torch.zeros(4, 6, dtype=torch.float64), out=torch.empty(3, 6, dtype=torch.float64))
    with pytest.raises(TypeError, match="float64 robot"):
        FusedFD(load_robot("ur10", dtype=torch.float32), VirtualModel(1.0))
