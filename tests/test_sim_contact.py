"""The implicit contact system: closed-form blocks equal J^T K J, and the Schur solve solves it."""

import numpy as np
import warp as wp

from warp_assembly.sim.contact import ImplicitSystem, add_point_contact, damping_matrix, point_contact, solve_blocks


@wp.kernel
def _blocks_kernel(d: wp.array(dtype=float), n: wp.array(dtype=wp.vec3), r: wp.array(dtype=wp.vec3),
                   w: wp.array(dtype=wp.vec3), s_prev: wp.array(dtype=wp.vec3), P: wp.array(dtype=wp.mat33),
                   Q: wp.array(dtype=wp.mat33), R: wp.array(dtype=wp.mat33), K: wp.array(dtype=wp.mat33),
                   F: wp.array(dtype=wp.vec3), u: wp.array(dtype=wp.spatial_vector)):
    i = wp.tid()
    s = ImplicitSystem()
    s.P = wp.identity(n=3, dtype=float) * 3.0
    s.Q = wp.mat33(0.0)
    s.R = wp.identity(n=3, dtype=float) * 2.0
    s.b1 = wp.vec3(1.0, -2.0, 0.5)
    s.b2 = wp.vec3(0.1, 0.2, -0.3)
    # every other point carries a friction anchor, so both the sticking and the slipping blocks are checked
    pc = point_contact(d[i], n[i], w[i], wp.vec3(0.0), s_prev[i], i % 2, 0.005, 2.0e5, 50.0, 1.0e-5, 0.8, 2.0e5,
                       1.0e6, 1.0e-6, 1.0e-4)
    out = add_point_contact(s, pc, n[i], r[i])
    P[i] = out.P
    Q[i] = out.Q
    R[i] = out.R
    K[i] = damping_matrix(pc.c_n, pc.c_t, n[i])
    F[i] = pc.f
    u[i] = solve_blocks(out.P, out.Q, out.R, out.b1, out.b2)


def skew(r):
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def test_closed_form_blocks_equal_jacobian_products_and_solve():
    rng = np.random.default_rng(0)
    N = 64
    n = rng.normal(size=(N, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    r = rng.normal(size=(N, 3)) * 0.01
    w = rng.normal(size=(N, 3)) * 1e-3
    d = rng.uniform(1e-6, 5e-5, size=N)
    s_prev = rng.normal(size=(N, 3)) * 1e-7
    out = [wp.zeros(N, dtype=wp.mat33) for _ in range(4)] + [wp.zeros(N, dtype=wp.vec3), wp.zeros(N, dtype=wp.spatial_vector)]
    wp.launch(_blocks_kernel, dim=N, inputs=[wp.array(d, dtype=float), wp.array(n, dtype=wp.vec3),
                                             wp.array(r, dtype=wp.vec3), wp.array(w, dtype=wp.vec3),
                                             wp.array(s_prev, dtype=wp.vec3)], outputs=out)
    P, Q, R, K, F, u = (a.numpy().astype(np.float64) for a in out)
    for i in range(N):
        J = np.hstack([np.eye(3), -skew(r[i])])  # point velocity = J [v, omega]
        A = np.diag([3.0, 3, 3, 2, 2, 2]) + J.T @ K[i] @ J
        scale = np.abs(A).max()
        assert np.allclose(P[i], A[:3, :3], atol=1e-6 * scale)
        assert np.allclose(Q[i], A[:3, 3:], atol=1e-6 * scale)
        assert np.allclose(R[i], A[3:, 3:], atol=1e-6 * scale)
        b = np.concatenate([[1.0, -2.0, 0.5], [0.1, 0.2, -0.3]]) + J.T @ F[i]
        assert np.allclose(A @ u[i], b, rtol=1e-3, atol=1e-4 * np.abs(b).max())
    # K is symmetric positive definite: damping never adds energy
    assert (np.linalg.eigvalsh(K) > 0).all()
