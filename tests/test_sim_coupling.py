"""The coupling spring-damper (``warp_assembly/sim/coupling.py``) against hand-computed oracles.

Three levels: the wrench ``coupling_wrench`` returns for generic states (scipy's rotations as the oracle of
the rotation error), the implicit-system blocks ``add_coupling`` adds, and a coupled free part in the
simulator against the scalar recursion of the same linearly implicit step, done by hand in float64 (a
rotation about one fixed axis from a generic orientation, so the 3-D step reduces to a scalar one exactly).
"""

import numpy as np
import pytest
import torch
import warp as wp
from scipy.spatial.transform import Rotation

from warp_assembly.sim import AssemblySim
from warp_assembly.sim.contact import ImplicitSystem
from warp_assembly.sim.coupling import CouplingConfig, CouplingParams, add_coupling, coupling_wrench
from warp_assembly.tasks.library import make_task

CFG = CouplingConfig(k_lin=3.0e4, k_rot=1.5e3, c_lin=150.0, c_rot=4.0)
H = 0.005


@wp.kernel
def _coupling_kernel(c: CouplingParams, h: float, p: wp.array(dtype=wp.vec3), q: wp.array(dtype=wp.quat),
                     v: wp.array(dtype=wp.vec3), w: wp.array(dtype=wp.vec3), p_t: wp.array(dtype=wp.vec3),
                     q_t: wp.array(dtype=wp.quat), v_t: wp.array(dtype=wp.vec3), w_t: wp.array(dtype=wp.vec3),
                     wrench: wp.array(dtype=wp.spatial_vector), blocks: wp.array2d(dtype=wp.mat33),
                     rhs: wp.array2d(dtype=wp.vec3)):
    i = wp.tid()
    wrench[i] = coupling_wrench(c, p[i], q[i], v[i], w[i], p_t[i], q_t[i], v_t[i], w_t[i])
    s = ImplicitSystem()  # all zero: what add_coupling returns is the coupling's share alone
    s = add_coupling(s, c, h, p[i], q[i], p_t[i], q_t[i], v_t[i], w_t[i])
    blocks[i, 0] = s.P
    blocks[i, 1] = s.Q
    blocks[i, 2] = s.R
    rhs[i, 0] = s.b1
    rhs[i, 1] = s.b2


def _states(n, seed=0):
    """Generic states and targets: random poses, twists, and targets within 1 rad of the part (some given
    as the negated quaternion, the same rotation)."""
    rng = np.random.default_rng(seed)
    q = Rotation.random(n, random_state=seed)
    rv = rng.normal(size=(n, 3))
    rv *= (rng.uniform(0.05, 1.0, n) / np.linalg.norm(rv, axis=1))[:, None]
    q_t = Rotation.from_rotvec(rv) * q  # q_t q^-1 = exp(rv)
    qt_xyzw = q_t.as_quat()
    qt_xyzw[::2] *= -1.0  # -q is the same rotation: the error goes the short way round regardless

    def vec(scale):
        return rng.normal(scale=scale, size=(n, 3))

    return {"p": vec(0.01), "q": q.as_quat(), "v": vec(0.1), "w": vec(1.0), "p_t": vec(0.01), "q_t": qt_xyzw,
            "v_t": vec(0.1), "w_t": vec(1.0)}, rv


def _run(st):
    n = len(st["p"])
    arr = {k: wp.array(x.astype(np.float32), dtype=wp.quat if k.startswith("q") else wp.vec3) for k, x in st.items()}
    wrench = wp.zeros(n, dtype=wp.spatial_vector)
    blocks = wp.zeros((n, 3), dtype=wp.mat33)
    rhs = wp.zeros((n, 2), dtype=wp.vec3)
    wp.launch(_coupling_kernel, dim=n, inputs=[CFG.to_warp(), H, arr["p"], arr["q"], arr["v"], arr["w"], arr["p_t"],
                                               arr["q_t"], arr["v_t"], arr["w_t"]], outputs=[wrench, blocks, rhs])
    return wrench.numpy().astype(float), blocks.numpy().astype(float), rhs.numpy().astype(float)


def test_coupling_wrench_equals_the_spring_damper_by_hand():
    """f = k_lin (p* - p) + c_lin (v* - v), tau = k_rot rotvec(q* q^-1) + c_rot (omega* - omega): a damper
    opposes the motion relative to the target, a spring pulls towards it."""
    st, rv = _states(32)
    wrench, _, _ = _run(st)
    f = CFG.k_lin * (st["p_t"] - st["p"]) + CFG.c_lin * (st["v_t"] - st["v"])
    err = (Rotation.from_quat(st["q_t"]) * Rotation.from_quat(st["q"]).inv()).as_rotvec()
    np.testing.assert_allclose(err, rv, atol=1e-9)  # the oracle's own rotation error is the one built in
    tau = CFG.k_rot * err + CFG.c_rot * (st["w_t"] - st["w"])
    np.testing.assert_allclose(wrench[:, :3], f, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(wrench[:, 3:], tau, rtol=1e-4, atol=5e-3)
    # the damper's share alone, separated from the spring's: at the target pose only (v* - v), (w* - w) act
    at = dict(st, p_t=st["p"], q_t=st["q"])
    wrench0, _, _ = _run(at)
    np.testing.assert_allclose(wrench0[:, :3], CFG.c_lin * (st["v_t"] - st["v"]), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(wrench0[:, 3:], CFG.c_rot * (st["w_t"] - st["w"]), rtol=1e-5, atol=1e-5)
    # a part spinning at the target pose is braked: the torque does negative work on it
    still = dict(at, w_t=np.zeros_like(st["w"]), v_t=np.zeros_like(st["v"]))
    wrench1, _, _ = _run(still)
    assert (np.einsum("ij,ij->i", wrench1[:, 3:], st["w"]) < 0).all()
    assert (np.einsum("ij,ij->i", wrench1[:, :3], st["v"]) < 0).all()


def test_add_coupling_is_the_implicit_form_of_the_same_wrench():
    """The system's share: (k h + c) I on the diagonal blocks, k e + c u* on the right-hand side; at the new
    twist u' it predicts the wrench k (e - h u') + c (u* - u') of the new state (exact for the translation,
    to first order in h for the rotation)."""
    st, rv = _states(32, seed=1)
    _, blocks, rhs = _run(st)
    eye = np.eye(3)
    np.testing.assert_allclose(blocks[:, 0], np.broadcast_to((CFG.k_lin * H + CFG.c_lin) * eye, (32, 3, 3)), rtol=1e-6)
    np.testing.assert_allclose(blocks[:, 1], 0.0, atol=0)
    np.testing.assert_allclose(blocks[:, 2], np.broadcast_to((CFG.k_rot * H + CFG.c_rot) * eye, (32, 3, 3)), rtol=1e-6)
    np.testing.assert_allclose(rhs[:, 0], CFG.k_lin * (st["p_t"] - st["p"]) + CFG.c_lin * st["v_t"], rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(rhs[:, 1], CFG.k_rot * rv + CFG.c_rot * st["w_t"], rtol=1e-4, atol=5e-3)


def _axis_quat(theta, axis, q0):
    """Thesis-order quaternions of exp(theta axis) q0 (world-frame rotation by theta about axis)."""
    r = Rotation.from_rotvec(np.outer(theta, axis)) * q0
    xyzw = r.as_quat()
    return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)


@pytest.mark.parametrize("moving", [False, True], ids=["target_at_rest", "target_moving"])
def test_coupled_free_part_follows_the_hand_computed_implicit_step(device, moving):
    """A free part (5 cm above everything, isotropic inertia) held by the coupling, starting off its target
    and spinning about a generic axis ``a`` from a generic orientation; the target rests or moves and turns
    about ``a``. Per axis the implicit step is scalar:

        (m/h + d + k h + c) u' = m u / h + k (x* - x) + c u*,   x <- x + h u'

    for the position along each axis and for the angle about ``a`` (the target of substep s is the frame's
    end target moved back by (S - 1 - s) h). The simulator must follow it, its coupling wrench must be
    k (x* - x') + c (u* - u') averaged over the substeps, and its contact wrench must vanish (free space)."""
    task = make_task("toy_brick")
    sim = AssemblySim(task, 1, device=device, coupling=CFG, threads=1)
    prm = sim.params
    S, h, m, I_ = prm.substeps, prm.dt, prm.mass, prm.inertia[0]
    assert prm.inertia == (I_, I_, I_)
    axis = np.array([0.36, -0.48, 0.8])  # unit
    q0 = Rotation.from_rotvec([0.4, -0.9, 0.3])
    p0 = np.array([0.03, 0.0, 0.06])
    theta, w = 0.02, 0.8  # rad, rad/s about the axis
    pos, vel = p0 + np.array([1e-3, -5e-4, 2e-4]), np.array([0.02, 0.0, -0.01])
    w_t = 1.5 if moving else 0.0
    v_t = np.array([0.01, -0.02, 0.005]) if moving else np.zeros(3)
    start = np.concatenate([pos, _axis_quat([theta], axis, q0)[0]])
    sim.reset(torch.tensor(start, dtype=torch.float32)[None],
              start_twists=torch.tensor(np.concatenate([vel, w * axis]), dtype=torch.float32)[None])

    def scalar_step(x, u, x_t, u_t, mass, d, k, c):
        u = (mass * u / h + k * (x_t - x) + c * u_t) / (mass / h + d + k * h + c)
        x = x + h * u
        return x, u, k * (x_t - x) + c * (u_t - u)

    for frame in range(12):
        t_end = (frame + 1) * prm.frame_dt
        P_T, TH_T = p0 + v_t * t_end, w_t * t_end
        target = np.concatenate([P_T, _axis_quat([TH_T], axis, q0)[0]])
        twist = np.concatenate([v_t, w_t * axis])
        s = sim.step(torch.zeros(1, 6), torch.tensor(target, dtype=torch.float32)[None],
                     torch.tensor(twist, dtype=torch.float32)[None])
        f_sum, tau_sum = np.zeros(3), 0.0
        for sub in range(S):
            back = (S - 1 - sub) * h
            pos, vel, f = scalar_step(pos, vel, P_T - back * v_t, v_t, m, prm.d_lin, CFG.k_lin, CFG.c_lin)
            theta, w, tau = scalar_step(theta, w, TH_T - back * w_t, w_t, I_, prm.d_rot, CFG.k_rot, CFG.c_rot)
            f_sum, tau_sum = f_sum + f, tau_sum + tau
        assert int(s.status[0]) == 0
        x, xd = s.x[0].double().numpy(), s.x_dot[0].double().numpy()
        np.testing.assert_allclose(x[:3], pos, atol=2e-7)
        q_ref = _axis_quat([theta], axis, q0)[0]
        assert min(np.abs(x[3:] - q_ref).max(), np.abs(x[3:] + q_ref).max()) < 2e-6, (frame, x[3:], q_ref)
        np.testing.assert_allclose(xd[:3], vel, rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(xd[3:], w * axis, rtol=1e-4, atol=1e-5)
        cw = s.coupling_wrench[0].double().numpy()
        np.testing.assert_allclose(cw[:3], f_sum / S, rtol=1e-3, atol=1e-3)
        np.testing.assert_allclose(cw[3:], tau_sum / S * axis, rtol=1e-3, atol=1e-4)
        np.testing.assert_allclose(s.contact_wrench[0].double().numpy(), 0.0, atol=2e-3)
