"""The normal-force floor (issue 10): a contact that is letting go never pulls the active part back."""

import math

import numpy as np
import pytest
import torch
import warp as wp

from warp_assembly.sim import AssemblySim
from warp_assembly.sim.contact import contact_coefficients
from warp_assembly.tasks.library import make_task


@wp.kernel
def _coeffs(d: wp.array(dtype=float), vn: wp.array(dtype=float), out: wp.array(dtype=wp.vec2)):
    i = wp.tid()
    n = wp.vec3(0.0, 0.0, 1.0)
    out[i] = contact_coefficients(d[i], n, wp.vec3(0.0), n * vn[i], 0.005, 2.0e5, 50.0, 1.0e-5, 0.8, 1.0e6, 1.0e-6)


def test_one_point_never_pulls_whatever_the_free_velocity():
    """One point against the rest of the system ``A`` (mass/h + damping): lambda' = k_p d - c_n v' >= 0,
    with v' the implicit step's solution for a contact-free velocity ``vn`` (module docstring of contact.py)."""
    d = np.repeat(np.array([1e-7, 1e-6, 5e-6, 2e-5, 1e-4, 1e-3], np.float32), 7)
    vn = np.tile(np.array([-0.01, 0.0, 1e-6, 1e-4, 1e-3, 1e-2, 1.0], np.float32), 6)
    out = wp.zeros(len(d), dtype=wp.vec2, device="cpu")
    wp.launch(_coeffs, dim=len(d), inputs=[wp.array(d, dtype=float), wp.array(vn, dtype=float)], outputs=[out])
    c = out.numpy()
    A = 0.1 / 0.005 + 2000.0
    v_new = (A * vn + 2.0e5 * d) / (A + c[:, 0])
    lam = 2.0e5 * d - c[:, 0] * v_new
    assert (c[:, 0] >= 0).all() and (c[:, 1] >= 0).all()
    assert (lam >= -1e-5 * 2.0e5 * d).all()  # float rounding only
    # without the floor the same point pulls
    c_full = 2.0e5 * 0.005 + 50.0 * np.minimum(d / 1e-5, 1.0)
    assert (2.0e5 * d - c_full * (A * vn + 2.0e5 * d) / (A + c_full)).min() < -1.0
    # approaching or resting points keep the full damping k_p h + k_d ramp
    full = 2.0e5 * 0.005 + 50.0 * np.minimum(d / 1e-5, 1.0)
    keep = vn <= 0
    assert np.allclose(c[keep, 0], full[keep], rtol=1e-6)


def test_pulled_off_the_floor_the_contact_never_pulls(device):
    """An upright peg pressed onto the hole's flat floor, then pulled up hard: every contact normal is +z and
    friction acts sideways, so the contact force along z is the normal force alone, and it must stay >= 0.
    (Before the floor: -19 / -98 / -490 N in the release frame for pulls of 40 / 200 / 1000 N.)"""
    task = make_task("peg_in_hole")
    sim = AssemblySim(task, 1, device=device)
    sim.reset(torch.tensor([[0.0, 0.0, 0.0005, 1.0, 0.0, 0.0, 0.0]]))
    push = torch.zeros(1, 6)
    push[0, 2] = -20.0
    for _ in range(60):
        s = sim.step(push)
    assert s.contacts[0] > 0 and s.contact_wrench[0, 2] == pytest.approx(20.0, rel=1e-3)
    x0, v0 = s.x.cpu().clone(), s.x_dot.cpu().clone()
    for pull in (40.0, 200.0, 1000.0):
        sim.reset(x0, start_twists=v0)
        f = torch.zeros(1, 6)
        f[0, 2] = pull
        fz = [float(sim.step(f).contact_wrench[0, 2]) for _ in range(5)]
        assert not sim.unstable()
        # the reported wrench is M (u' - u)/h + D u' - f_h in float32: rounding of order 1e-5 * pull
        assert min(fz) >= -1e-5 * pull - 1e-3, (pull, fz)
        assert sim.state().x[0, 2] > x0[0, 2] + 0.9 * 0.05 * pull / 2000.0  # it came free at ~ f / d_lin
