"""Mappings of Fig. 5.8: limits and identities that must hold if the implementations are right."""

import math

import pytest
import torch

from fdcc_batched import load_robot, make_mapping


def well_conditioned_q(robot, batch, seed, max_cond=30.0):
    q = robot.sample_configurations(8 * batch, torch.Generator().manual_seed(seed))
    s = torch.linalg.svdvals(robot.jacobian(q))
    keep = (s[:, 0] / s[:, -1]) < max_cond
    assert keep.sum() >= batch
    return q[keep][:batch]


@pytest.mark.parametrize("name", ["ur10", "lwa4p", "kr16_2", "panda"])
def test_ji_times_j_is_identity(name):
    robot = load_robot(name)
    q = well_conditioned_q(robot, 64, 0)
    C = robot.mapping("ji").cartesian_matrix(q)
    torch.testing.assert_close(C, torch.eye(6, dtype=torch.float64).expand_as(C), atol=1e-10, rtol=0)
    if robot.dof == 6:
        M = robot.mapping("ji").joint_matrix(q) @ robot.jacobian(q)
        torch.testing.assert_close(M, torch.eye(6, dtype=torch.float64).expand_as(M), atol=1e-10, rtol=0)


@pytest.mark.parametrize("name", ["ur10", "kr16_2", "panda"])
def test_fd_converges_to_ji_as_gamma_grows(name):
    robot = load_robot(name)
    q = well_conditioned_q(robot, 64, 1)
    eye = torch.eye(6, dtype=torch.float64)
    errs = [(robot.mapping("fd", gamma=g).cartesian_matrix(q) - eye).abs().amax().item() for g in (1e1, 1e3, 1e5, 1e7)]
    assert all(b < 0.5 * a for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-4


def test_fd_at_gamma_one_decouples_better_than_jt():
    """Off-diagonal spread of J □ over random configurations (the heat-map claim of section 5.2.2)."""
    robot = load_robot("ur10")
    q = robot.sample_configurations(2000, torch.Generator().manual_seed(2))
    off = ~torch.eye(6, dtype=torch.bool)
    spread = {n: robot.mapping(n, **p).cartesian_matrix(q).std(0)[off].mean().item()
              for n, p in [("jt", {}), ("fd", {"gamma": 1.0})]}
    assert spread["fd"] < spread["jt"]


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_dls_tends_to_pseudoinverse_and_damps(name):
    robot = load_robot(name)
    q = well_conditioned_q(robot, 32, 3)
    J = robot.jacobian(q)
    pinv = torch.linalg.pinv(J)
    torch.testing.assert_close(make_mapping("dls", alpha=0.0).joint_matrix(J), pinv, atol=1e-9, rtol=0)
    err = [(make_mapping("dls", alpha=a).joint_matrix(J) - pinv).abs().amax().item() for a in (1e-1, 1e-2, 1e-3)]
    assert err[0] > err[1] and err[2] < 0.02 * err[1], err  # O(alpha^2) once alpha << sigma_min
    # sigma_i / (sigma_i^2 + alpha^2): the damped singular values
    s = torch.linalg.svdvals(J)
    alpha = 0.3
    s_dls = torch.linalg.svdvals(make_mapping("dls", alpha=alpha).joint_matrix(J))
    expected = torch.sort(s / (s**2 + alpha**2), descending=True).values
    torch.testing.assert_close(s_dls, expected, atol=1e-10, rtol=0)


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_sdls_limits(name):
    robot = load_robot(name)
    q = well_conditioned_q(robot, 32, 4)
    J = robot.jacobian(q)
    f = torch.randn(32, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(5))
    # no clamping active with a huge gamma_max: the pseudoinverse solution
    free = make_mapping("sdls", gamma_max=1e9).joint_acceleration(J, f)
    torch.testing.assert_close(free, (torch.linalg.pinv(J) @ f[..., None])[..., 0], atol=1e-9, rtol=0)
    # every joint component bounded by gamma_max (rad), whatever the input's size
    out = make_mapping("sdls").joint_acceleration(J, 1e3 * f)
    assert out.abs().amax().item() <= math.pi / 4 + 1e-12
    # stays finite at an exact singularity (UR10 wrist: q5 = 0)
    if name == "ur10":
        qs = torch.tensor([[0.3, -1.0, 1.2, -0.7, 0.0, 0.4]], dtype=torch.float64)
        out = robot.mapping("sdls").joint_acceleration(qs, torch.ones(1, 6, dtype=torch.float64))
        assert torch.isfinite(out).all() and out.abs().max() <= math.pi / 4 + 1e-12
        with pytest.raises(ValueError, match="non-linear"):
            robot.mapping("sdls").joint_matrix(qs)


@pytest.mark.parametrize("mapping, params", [("ji", {}), ("jt", {}), ("dls", {"alpha": 0.05}), ("sdls", {}),
                                             ("fd", {"gamma": 10.0})])
def test_batched_equals_looped(mapping, params):
    robot = load_robot("ur10")
    q = well_conditioned_q(robot, 6, 6)
    f = torch.randn(6, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(7))
    bm = robot.mapping(mapping, **params)
    batched = bm.joint_acceleration(q, f)
    cart = bm.cartesian_acceleration(q, f)
    for b in range(6):
        torch.testing.assert_close(bm.joint_acceleration(q[b:b + 1], f[b:b + 1]), batched[b:b + 1], atol=1e-12, rtol=0)
    torch.testing.assert_close(cart, (robot.jacobian(q) @ batched[..., None])[..., 0], atol=1e-12, rtol=0)
    if mapping != "sdls":
        torch.testing.assert_close((bm.joint_matrix(q) @ f[..., None])[..., 0], batched, atol=1e-10, rtol=0)


def test_mapping_errors():
    with pytest.raises(ValueError, match="unknown mapping 'xyz'"):
        make_mapping("xyz")
    with pytest.raises(TypeError, match=r"takes parameters \['alpha'\]"):
        make_mapping("dls", gamma=3)
    with pytest.raises(ValueError, match="alpha must be"):
        make_mapping("dls", alpha=-1.0)
    with pytest.raises(ValueError, match="needs the virtual inertia"):
        make_mapping("fd", gamma=1.0).joint_matrix(torch.zeros(1, 6, 6, dtype=torch.float64))
