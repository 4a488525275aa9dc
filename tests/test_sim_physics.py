"""Physics invariants of the assembly simulator: free motion (eq. 3.7), contact bounds, independence."""

import math

import pytest
import torch

from warp_assembly.sim import AssemblySim, SimParams
from warp_assembly.tasks.library import make_task


@pytest.fixture(scope="module")
def peg_task():
    return make_task("peg_in_hole")


def free_start(n, z=0.08):
    return torch.tensor([[0.0, 0.0, z, 1.0, 0.0, 0.0, 0.0]]).expand(n, 7)


def test_constant_wrench_gives_steady_twist_f_over_d(peg_task, device):
    p = peg_task.sim_params
    sim = AssemblySim(peg_task, 3, device=device)
    sim.reset(free_start(3))
    f = torch.zeros(3, 6)
    f[0, :3] = torch.tensor([10.0, -5.0, 3.0])
    f[1, 3:] = torch.tensor([0.3, 0.1, -0.2])
    f[2] = torch.tensor([4.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    for _ in range(20):
        s = sim.step(f)
    expect = torch.cat([f[:, :3] / p.d_lin, f[:, 3:] / p.d_rot], 1)
    nz = expect.abs() > 0
    rel = ((s.x_dot.cpu() - expect).abs()[nz] / expect.abs()[nz]).max()
    assert rel < 0.01
    assert s.x_dot.cpu()[~nz].abs().max() < 1e-6
    assert (s.contacts == 0).all()


def test_zero_wrench_does_not_drift(peg_task, device):
    sim = AssemblySim(peg_task, 2, device=device)
    start = free_start(2).clone()
    start[1, 3:] = torch.tensor([math.cos(0.2), math.sin(0.2), 0.0, 0.0])
    sim.reset(start)
    for _ in range(1000):  # 10 s
        s = sim.step(torch.zeros(2, 6))
    assert torch.allclose(s.x.cpu(), start, atol=1e-7)


def test_real_mass_is_not_scaled(peg_task, device):
    """Momentum decays with the true m / d_lin time constant: after one 5 ms substep the body is at steady speed."""
    sim = AssemblySim(peg_task, 1, device=device)
    sim.reset(free_start(1), start_twists=torch.tensor([[0.05, 0, 0, 0, 0, 0.0]]))
    s = sim.step(torch.zeros(1, 6))
    p = peg_task.sim_params
    assert p.mass == pytest.approx(0.1) and p.d_lin == pytest.approx(2000.0)
    # implicit Euler: v_k = v_0 (m/h / (m/h + d))^k, two substeps
    ratio = (p.mass / p.dt) / (p.mass / p.dt + p.d_lin)
    assert s.x_dot[0, 0].item() == pytest.approx(0.05 * ratio**2, rel=1e-3)


def test_penetration_bounded_by_contact_stiffness(peg_task, device):
    """Pressed onto the hole's bottom with the force limit, the depth stays below F / k_p."""
    sim = AssemblySim(peg_task, 1, device=device)
    sim.reset(free_start(1, z=0.0005))
    f = torch.tensor([[0.0, 0.0, -peg_task.force_limit, 0.0, 0.0, 0.0]])
    for _ in range(30):
        s = sim.step(f)
    assert s.contacts[0] > 10
    assert 0.0 < s.max_depth[0].item() <= peg_task.force_limit / peg_task.sim_params.k_p
    # resting: the contact wrench balances the push
    assert s.contact_wrench[0, 2].item() == pytest.approx(peg_task.force_limit, rel=0.02)


def test_random_wrench_fuzzing_stays_finite_and_shallow(device):
    task = make_task("peg_in_hole", size="12mm")
    B = 64
    g = torch.Generator().manual_seed(3)
    sim = AssemblySim(task, B, device=device)
    sim.reset(task.sample_start_poses(B, g))
    deepest = 0.0
    for i in range(300):
        f = (torch.rand(B, 6, generator=g) * 2 - 1) * torch.tensor([task.force_limit] * 3 + [task.torque_limit] * 3)
        f[:, 2] -= 0.5 * task.force_limit  # keep them pressing into the hole
        s = sim.step(f.clamp(-task.force_limit, task.force_limit))
        deepest = max(deepest, s.max_depth.max().item())
    assert sim.unstable() == {}
    assert torch.isfinite(s.x).all() and torch.isfinite(s.x_dot).all()
    assert deepest < 2 * task.force_limit / task.sim_params.k_p


def test_worlds_are_independent_and_deterministic(peg_task, device):
    B = 6
    starts = peg_task.sample_start_poses(B, torch.Generator().manual_seed(0))
    f = torch.zeros(B, 6)
    f[:, 2] = -15.0

    def run(f_mod):
        sim = AssemblySim(peg_task, B, device=device)
        sim.reset(starts)
        for i in range(150):
            s = sim.step(f_mod(i))
        return s.x.cpu()

    base = run(lambda i: f)
    again = run(lambda i: f)
    assert torch.equal(base, again)

    def poked(i):
        g = f.clone()
        g[2, 3] = 2.0 * math.sin(i * 0.3)
        return g

    other = run(poked)
    keep = [b for b in range(B) if b != 2]
    assert torch.equal(base[keep], other[keep])
    assert not torch.equal(base[2], other[2])


def test_thread_chunks_give_identical_results(peg_task, device):
    starts = peg_task.sample_start_poses(8, torch.Generator().manual_seed(1))
    out = []
    for threads in (1, 3):
        sim = AssemblySim(peg_task, 8, device=device, threads=threads)
        sim.reset(starts)
        for _ in range(100):
            s = sim.step(torch.tensor([[0.0, 0.0, -10.0, 0.2, 0.0, 0.0]]).expand(8, 6))
        out.append(s.x.cpu())
    assert torch.equal(out[0], out[1])


def test_unstable_world_is_flagged_and_others_untouched(peg_task, device):
    params = SimParams(max_penetration=1e-3)
    sim = AssemblySim(peg_task, 3, params=params, device=device)
    starts = free_start(3).clone()
    starts[1, 2] = -0.01  # peg's bottom 10 mm inside the plate
    sim.reset(starts)
    s = sim.step(torch.zeros(3, 6))
    assert sim.unstable() == {1: "penetration"}
    assert torch.equal(s.x[[0, 2]].cpu(), starts[[0, 2]])
    frozen = s.x[1].clone()
    s = sim.step(torch.ones(3, 6))
    assert torch.equal(s.x[1], frozen)  # a flagged world stays frozen
    sim.reset(free_start(1), worlds=[1])
    assert sim.unstable() == {}


def test_nonfinite_wrench_flag_mode_isolates_the_world(peg_task, device):
    sim = AssemblySim(peg_task, 2, device=device, nonfinite_input="flag")
    sim.reset(free_start(2))
    f = torch.zeros(2, 6)
    f[0, 1] = float("nan")
    f[1, 0] = 5.0
    s = sim.step(f)
    assert sim.unstable() == {0: "nonfinite_input"}
    assert s.x_dot[1, 0].item() > 0


def test_cached_cluster_masks_do_not_change_results(device):
    """Masks reused across substeps/frames (padded balls) give bit-identical trajectories to masks
    recomputed every substep."""
    task = make_task("toy_brick")
    starts = task.sample_start_poses(6, torch.Generator().manual_seed(2))
    out = []
    for pad in (None, 1e-9):
        sim = AssemblySim(task, 6, device=device)
        if pad is not None:
            sim._step_params.cache_pad = pad  # any motion invalidates: recompute every substep
        sim.reset(starts)
        for i in range(250):
            f = torch.tensor([[-15.0, 0.0, -8.0, 0.0, 1.5 * math.sin(0.2 * i), 0.0]]).expand(6, 6)
            s = sim.step(f)
        out.append((s.x.cpu(), s.contacts.cpu()))
    assert (out[0][1] > 0).any()
    assert torch.equal(out[0][0], out[1][0])


def test_free_rotation_from_generic_orientations_turns_about_world_axes(device):
    """The pose update is in the world frame: a constant torque ``tau`` about a world axis ``a`` turns a
    free part (isotropic inertia, so ``omega`` stays along ``a``) to ``exp(theta a) q0`` whatever its start
    ``q0``; a body-frame update would give ``q0 exp(theta a)``. ``theta`` is the sum of ``h |omega_k|`` of the
    implicit-Euler recursion ``(I/h + d) omega' = I omega/h + tau`` from the start spin (along ``a`` too)."""
    from scipy.spatial.transform import Rotation

    task = make_task("peg_in_hole")
    p = task.sim_params
    I_ = p.inertia[0]
    assert p.inertia == (I_, I_, I_)
    axes = torch.tensor([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [-0.36, 0.48, 0.8]], dtype=torch.float64)
    q0 = Rotation.from_rotvec([[0.9, 0.0, 0.0], [0.3, -1.2, 0.5], [-1.0, 0.7, 2.0]])
    tau = torch.tensor([4.0, 5.0, 3.0], dtype=torch.float64)  # N m: about 1 rad/s at d_rot = 5
    w0 = torch.tensor([0.0, 2.0, -1.0], dtype=torch.float64)  # rad/s, along each axis
    B = len(axes)
    start = free_start(B).clone()
    xyzw = q0.as_quat()
    start[:, 3] = torch.tensor(xyzw[:, 3])
    start[:, 4:] = torch.tensor(xyzw[:, :3])
    sim = AssemblySim(task, B, device=device)
    sim.reset(start, start_twists=torch.cat([torch.zeros(B, 3, dtype=torch.float64), w0[:, None] * axes], 1).float())
    f = torch.cat([torch.zeros(B, 3, dtype=torch.float64), tau[:, None] * axes], 1).float()
    w, theta = w0.clone(), torch.zeros(B, dtype=torch.float64)
    for _ in range(100):  # 1 s
        s = sim.step(f)
        for _ in range(p.substeps):
            w = (I_ * w / p.dt + tau) / (I_ / p.dt + p.d_rot)
            theta += p.dt * w
    assert sim.unstable() == {} and (s.contacts == 0).all()
    assert theta.min() > 0.5  # far enough round that the frames differ by much more than the tolerance
    world = Rotation.from_rotvec((theta[:, None] * axes).numpy()) * q0
    body = q0 * Rotation.from_rotvec((theta[:, None] * axes).numpy())
    got = Rotation.from_quat(torch.cat([s.x[:, 4:], s.x[:, 3:4]], 1).double().cpu().numpy())
    assert (world.inv() * got).magnitude().max() < 1e-4
    assert ((body.inv() * world).magnitude() > 0.1).all()  # a body-frame update would be off by this much
    torch.testing.assert_close(s.x_dot[:, 3:].double().cpu(), w[:, None] * axes, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(s.x[:, :3].cpu(), start[:, :3], atol=1e-7, rtol=0)  # no torque moves the centre
