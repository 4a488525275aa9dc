"""The differentiable path: same trajectory as the fused simulator, tape gradients against central differences."""

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import warp as wp

from warp_assembly.geometry.sdf import SdfShape
from warp_assembly.sim import AssemblySim
from warp_assembly.sim.differentiable import ContactParams, DiffSim, sdf_distance_normal, trajectory_loss
from warp_assembly.sim.fit_contact import fit_contact_parameter, record_reference, sliding_case
from warp_assembly.tasks.library import make_task

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def task():
    return make_task("peg_in_hole")


@pytest.fixture(scope="module")
def dsim(task, device):
    return DiffSim(task, device=device)


def weighted_final(traj, c: torch.Tensor) -> float:
    """Objective ``sum(c * x_T)`` in float64 from a trajectory."""
    return float((wp.to_torch(traj.x)[-1].cpu().double() * c.double()).sum())


def backprop_final(traj, tape, c: torch.Tensor) -> None:
    g = torch.zeros(tuple(traj.x.shape), dtype=torch.float32)
    g[-1] = c
    tape.backward(grads={traj.x: wp.array(g.numpy(), dtype=wp.float32, device=traj.x.device)})


def contact_with(task, device, **values) -> ContactParams:
    return ContactParams.from_sim_params(replace(task.sim_params, **values), device, requires_grad=False)


def contact_fd(dsim, task, device, starts, f, c, name: str, value: float, eps: float) -> float:
    """Central difference of ``sum(c * x_T)`` in the contact parameter ``name`` around ``value``."""
    j = [weighted_final(dsim.rollout(starts, f, contact_with(task, device, **{name: value + s * eps}),
                                     requires_grad=False)[0], c) for s in (1.0, -1.0)]
    return (j[0] - j[1]) / (2 * eps)


def rel_err(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def test_differentiable_path_equals_fused_path(task, dsim, device):
    """~100 frames sliding on the plate plus a tilted peg pushed onto the hole's rim (passive edge samples)."""
    starts, f = sliding_case(task, 2, 100, torch.Generator().manual_seed(3))
    tilt = 0.05
    rim = torch.tensor([[0.0, 0.0012, task.info["entry_z"] + 1e-4, math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0]])
    starts = torch.cat([starts, rim])
    f = torch.cat([f, torch.tensor([0.0, 0.0, -10.0, 0.0, 0.3, 0.0]).expand(100, 1, 6)], 1).contiguous()
    x_ref = record_reference(task, task.sim_params, starts, f, device=device).cpu()
    sim = AssemblySim(task, 3, device=device)
    sim.reset(starts)
    fused_contacts = torch.stack([sim.step(f[t]).contacts.cpu() for t in range(100)])
    traj, tape = dsim.rollout(starts, f, requires_grad=False)
    assert tape is None
    x = wp.to_torch(traj.x).cpu()
    contacts = wp.to_torch(traj.contacts).cpu()
    assert (contacts[10:] > 0).all(), "the case must stay in contact"
    # a sample grazing the surface (|phi| ~ float rounding) may count on one path and not the other: they
    # evaluate the same expressions in a different order
    assert (contacts - fused_contacts).abs().max() <= 1
    assert (contacts == fused_contacts).float().mean() >= 0.99
    assert (x[:, :, :3] - x_ref[:, :, :3]).abs().max() <= 1e-5
    assert (x[:, :, 3:] - x_ref[:, :, 3:]).abs().max() <= 1e-5
    # the recorded (tape) run gives the same trajectory as the tape-less one
    traj_g, _ = dsim.rollout(starts, f, requires_grad=True)
    assert torch.equal(wp.to_torch(traj_g.x).cpu(), x)


def test_sdf_adjoint_matches_central_differences(task, device):
    """Warp's own adjoint of ``sdf_eval_normal`` is wrong when a cut owns the point; ours must not be."""

    @wp.kernel
    def probe(shape: SdfShape, pts: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
        i = wp.tid()
        dn = sdf_distance_normal(shape, pts[i], 1.0e-5)
        out[i] = dn[3] + 0.3 * dn[0] + 0.7 * dn[1] + 0.2 * dn[2]

    shape = task.passive.sdf_shape(device)
    # inside the hole (cylinder cut: curved), above the plate (box), near the hole's wall below the top
    pts = np.array([[0.003, 0.001, 0.004], [0.0, 0.0035, 0.0], [0.01, 0.012, 0.0049], [0.0035, 0.0, -0.005]])

    def run(p, grad=False):
        a = wp.array(p.astype(np.float32), dtype=wp.vec3, device=device, requires_grad=grad)
        out = wp.zeros(len(p), dtype=float, device=device, requires_grad=grad)
        tape = wp.Tape()
        with tape:
            wp.launch(probe, len(p), inputs=[shape, a], outputs=[out], device=device)
        if grad:
            tape.backward(grads={out: wp.ones(len(p), dtype=float, device=device)})
            return a.grad.numpy()
        return out.numpy().astype(np.float64)

    g = run(pts, grad=True)
    fd = np.stack([(run(pts + e) - run(pts - e)) / 2e-6 for e in np.eye(3) * 1e-6], 1)
    assert np.abs(g - fd).max() <= 0.01 * np.abs(fd).max()
    assert np.abs(g[0]).max() > 10.0  # the curvature term is there (1 / r of the hole)


def test_free_motion_gradient_wrt_f_h(dsim, device):
    starts = torch.tensor([[0.0, 0.0, 0.08, 1.0, 0.0, 0.0, 0.0],
                           [0.01, 0.0, 0.07, math.cos(0.1), math.sin(0.1), 0.0, 0.0]])
    T = 20
    f = torch.empty(T, 2, 6)
    f[:, 0] = torch.tensor([5.0, -3.0, 2.0, 0.1, -0.2, 0.15])
    f[:, 1] = torch.tensor([-4.0, 2.0, 1.0, 0.05, 0.1, -0.3])
    c = torch.randn(2, 7, generator=torch.Generator().manual_seed(0))
    traj, tape = dsim.rollout(starts, f)
    backprop_final(traj, tape, c)
    grad = wp.to_torch(traj.f_h.grad).cpu()
    assert grad.shape == (T, 2, 6)
    for t, b, k in [(0, 0, 0), (0, 0, 4), (10, 1, 2), (19, 1, 5), (5, 0, 3)]:
        eps = 0.05 if k < 3 else 0.005
        fp, fm = f.clone(), f.clone()
        fp[t, b, k] += eps
        fm[t, b, k] -= eps
        fd = (weighted_final(dsim.rollout(starts, fp, requires_grad=False)[0], c)
              - weighted_final(dsim.rollout(starts, fm, requires_grad=False)[0], c)) / (2 * eps)
        assert rel_err(grad[t, b, k].item(), fd) < 0.01, (t, b, k, grad[t, b, k].item(), fd)
    # world independence of the gradient: world 0's objective does not see world 1's wrench
    c0 = c.clone()
    c0[1] = 0.0
    traj, tape = dsim.rollout(starts, f)
    backprop_final(traj, tape, c0)
    assert (wp.to_torch(traj.f_h.grad)[:, 1] == 0).all()


def test_free_motion_gradient_wrt_d_lin(task, dsim, device):
    """Steady drift ``x_T = x_0 + f t / d_lin`` (eq. 3.7): d x_T / d d_lin = -f t / d_lin^2, and the FD agrees."""
    T = 30
    starts = torch.tensor([[0.0, 0.0, 0.08, 1.0, 0.0, 0.0, 0.0]])
    f = torch.tensor([5.0, -3.0, 2.0, 0.1, -0.2, 0.15]).expand(T, 1, 6).contiguous()
    c = torch.zeros(1, 7)
    c[0, :3] = torch.tensor([0.3, -1.0, 0.6])
    traj, tape = dsim.rollout(starts, f)
    backprop_final(traj, tape, c)
    g = traj.contact.grads()
    d = task.sim_params.d_lin
    fd = contact_fd(dsim, task, device, starts, f, c, "d_lin", d, 20.0)
    analytic = -float((c[0, :3] * f[0, 0, :3]).sum()) * T * task.sim_params.frame_dt / d**2
    assert rel_err(g["d_lin"], fd) < 0.01
    assert rel_err(g["d_lin"], analytic) < 0.01
    assert g["mu"] == 0.0 and g["k_p"] == 0.0  # no contact in free space


def test_orientation_gradient_at_zero_angular_velocity(dsim, device):
    starts = torch.tensor([[0.0, 0.0, 0.08, 1.0, 0.0, 0.0, 0.0]])
    f = torch.zeros(10, 1, 6)
    f[:, 0, 0] = 5.0
    c = torch.zeros(1, 7)
    c[0, 4] = 1.0  # qx at T
    traj, tape = dsim.rollout(starts, f)
    backprop_final(traj, tape, c)
    eps = 1e-3
    fp, fm = f.clone(), f.clone()
    fp[0, 0, 3] += eps
    fm[0, 0, 3] -= eps
    fd = (weighted_final(dsim.rollout(starts, fp, requires_grad=False)[0], c)
          - weighted_final(dsim.rollout(starts, fm, requires_grad=False)[0], c)) / (2 * eps)
    assert fd > 5e-4
    assert rel_err(wp.to_torch(traj.f_h.grad)[0, 0, 3].item(), fd) < 0.01


@pytest.mark.parametrize("lift_off, tolerance", [(False, 0.03), (True, 0.1)])
def test_sliding_contact_gradient_wrt_mu(task, dsim, device, lift_off, tolerance):
    """Pegs slide over the plate's top face (Coulomb sliding, away from stick/slip switching); with
    ``lift_off`` they are then pulled up until the broad phase culls them, so the backward pass must use
    each substep's own contact flags (leaving contact is itself a kink: hence the looser tolerance)."""
    starts, f = sliding_case(task, 2, 50, torch.Generator().manual_seed(1))
    if lift_off:
        f = torch.cat([f, torch.tensor([0.0, 0.0, 40.0, 0.0, 0.0, 0.0]).expand(30, 2, 6)]).contiguous()
    c = torch.randn(2, 7, generator=torch.Generator().manual_seed(2))
    mu = 0.5
    contact = ContactParams.from_sim_params(replace(task.sim_params, mu=mu), device, requires_grad=True)
    traj, tape = dsim.rollout(starts, f, contact)
    contacts = wp.to_torch(traj.contacts).cpu()
    assert (contacts[5:50] > 0).all()
    if lift_off:
        assert (contacts[55:] == 0).all()
    backprop_final(traj, tape, c)
    g = contact.grads()["mu"]
    fd = contact_fd(dsim, task, device, starts, f, c, "mu", mu, 0.01)
    assert abs(g) > 1e-4  # friction moves the pegs by millimetres per unit mu
    assert rel_err(g, fd) < tolerance


def test_loss_is_zero_on_its_own_trajectory_and_its_gradient_points_to_the_truth(task, dsim, device):
    starts, f = sliding_case(task, 1, 20, torch.Generator().manual_seed(4))
    traj, _ = dsim.rollout(starts, f, contact_with(task, device, mu=0.5), requires_grad=False)
    assert trajectory_loss(traj.x, wp.to_torch(traj.x).cpu(), rot_weight=1e-4).numpy()[0] == 0.0
    grads = []
    for mu in (0.4, 0.6):
        contact = ContactParams.from_sim_params(replace(task.sim_params, mu=mu), device, requires_grad=True)
        tr, tape = dsim.rollout(starts, f, contact)
        tape.backward(trajectory_loss(tr.x, traj.x, tape=tape))
        grads.append(contact.grads()["mu"])
    assert grads[0] < 0.0 < grads[1]


def test_fit_recovers_mu(task, dsim, device):
    starts, f = sliding_case(task, 2, 50, torch.Generator().manual_seed(0))
    x_ref = record_reference(task, replace(task.sim_params, mu=0.5), starts, f, device=device)
    res = fit_contact_parameter(dsim, starts, f, x_ref, name="mu", initial=0.8, iterations=20)
    assert abs(res.fitted - 0.5) / 0.5 < 0.1
    assert res.losses[int(np.argmin(res.losses))] < 0.01 * res.losses[0]


def test_bad_input_is_rejected(task, dsim, device):
    starts, f = sliding_case(task, 2, 3, torch.Generator().manual_seed(0))
    with pytest.raises(ValueError, match=r"\(T, 2, 6\)"):
        dsim.rollout(starts, f[:, :1])
    with pytest.raises(ValueError, match="shape"):
        dsim.rollout(starts[:, :6], f)
    bad = f.clone()
    bad[1, 0, 2] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        dsim.rollout(starts, bad)
    q = starts.clone()
    q[0, 3] = 2.0
    with pytest.raises(ValueError, match="unit"):
        dsim.rollout(q, f)
    contact = ContactParams.from_sim_params(task.sim_params, device)
    contact.k_p = wp.array([-1.0], dtype=wp.float32, device=device)
    with pytest.raises(ValueError, match="k_p"):
        dsim.rollout(starts, f, contact)
    with pytest.raises(ValueError, match="can fit"):
        fit_contact_parameter(dsim, starts, f, torch.zeros(4, 2, 7), name="k_d")
    with pytest.raises(ValueError, match="peg_in_hole"):
        sliding_case(make_task("toy_brick"), 1, 3, torch.Generator())


@pytest.mark.long
def test_fit_script_writes_results_and_plot(tmp_path):
    cmd = [sys.executable, str(ROOT / "scripts" / "fit_contact_params.py"), f"hydra.run.dir={tmp_path}",
           "case.worlds=1", "case.frames=10", "fit.iterations=2"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    res = json.loads((tmp_path / "results.json").read_text())
    assert res["parameter"] == "mu" and res["true"] == 0.5 and res["initial"] == 0.8
    assert len(res["loss_m2"]) == 2 and res["loss_m2"][1] < res["loss_m2"][0]
    assert (tmp_path / "fit_contact_params.png").stat().st_size > 0
