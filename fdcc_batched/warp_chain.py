"""Per-thread serial-chain kinematics and virtual inertia as Warp functions, for use inside other kernels.

The forward pass over the joint frames, the composite-rigid-body ``H`` and the Cholesky solve as ``@wp.func``'s,
so that a kernel evaluates FK, the Jacobian and the virtual inertia ``H`` (eq. 4.7) of one configuration in
registers and keeps computing with them: the FD mapping of :mod:`fdcc_batched.fused` and the fused control
cycle of :mod:`fdcc_batched.control.fused_cycle` are both built on them. :class:`ChainData` holds the chain as
arrays, so any serial revolute robot works; the DoF ``n`` is a compile-time constant, hence one function set
per ``n`` (:func:`chain_funcs`). Everything is float64.
"""


import functools
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from .virtual_model import BodyInertias

if TYPE_CHECKING:  # robot.py imports this module (through spd.py) at load time
    from .robot import Robot

f64 = wp.float64


@wp.struct
class ChainData:
    """A serial revolute chain: joint ``i``'s child frame is ``origin_i * Rot(axis_i, q_i)`` of its parent's;
    the end effector E sits at ``(ee_R, ee_p)`` in the last child frame; body ``i`` has ``mass[i]`` (kg), centre
    of mass ``com[i]`` (m) and rotational inertia ``inertia[i]`` (kg m², about the centre of mass) in frame ``i``."""

    origin_R: wp.array(dtype=wp.mat33d)
    origin_p: wp.array(dtype=wp.vec3d)
    axis: wp.array(dtype=wp.vec3d)
    ee_R: wp.mat33d
    ee_p: wp.vec3d
    mass: wp.array(dtype=f64)
    com: wp.array(dtype=wp.vec3d)
    inertia: wp.array(dtype=wp.mat33d)


def chain_data(robot: "Robot", bodies: BodyInertias, device: str) -> ChainData:
    """:class:`ChainData` of ``robot``'s chain with the inertias ``bodies``, on the Warp ``device``."""
    spec = robot.spec
    c = ChainData()
    c.origin_R = wp.array(np.ascontiguousarray(spec.origins[:, :3, :3]), dtype=wp.mat33d, device=device)
    c.origin_p = wp.array(np.ascontiguousarray(spec.origins[:, :3, 3]), dtype=wp.vec3d, device=device)
    c.axis = wp.array(np.ascontiguousarray(spec.axes), dtype=wp.vec3d, device=device)
    c.ee_R = wp.mat33d(*np.asarray(spec.T_n_E[:3, :3], float).reshape(-1).tolist())
    c.ee_p = wp.vec3d(*np.asarray(spec.T_n_E[:3, 3], float).tolist())
    c.mass = wp.array(np.asarray(bodies.mass, float), dtype=f64, device=device)
    c.com = wp.array(np.asarray(bodies.com, float), dtype=wp.vec3d, device=device)
    c.inertia = wp.array(np.asarray(bodies.inertia, float), dtype=wp.mat33d, device=device)
    return c


@functools.cache
def chain_funcs(n: int) -> SimpleNamespace:
    """Warp functions and types for an ``n``-joint chain (cached; each call site specialises them).

    Returns a namespace with the types ``Vn`` (n-vector), ``Mn3``, ``Mnn``, ``M3n3``, ``M6n`` and:

    - ``forward(q: Vn, chain) -> (R_E, p_E, Z, V, Hb, Ibar)``: end-effector rotation/position in the base
      frame, joint axes ``z_i`` (rows of ``Z``), ``v_i = p_i x z_i`` (rows of ``V``), body first moments
      ``m_i c_i`` and rotational inertias about the base origin (3x3 blocks of ``Ibar``).
    - ``crba(Z, V, Hb, Ibar, chain) -> H``: joint-space inertia by composite rigid bodies.
    - ``jacobian(Z, V, p) -> J``: ``(6, n)`` geometric Jacobian at the point ``p`` (base frame, linear rows
      first): column ``i`` is ``(z_i x p + v_i, z_i)``.
    - ``cholesky(H) -> (C, ok)``: ``H = C C^T`` (lower ``C``), ``ok = 0`` if ``H`` is not positive definite.
    - ``cholesky_solve(C, b) -> x``: ``x = (C C^T)^-1 b``.
    """
    Vn = wp.types.vector(length=n, dtype=f64)
    Mn3 = wp.types.matrix(shape=(n, 3), dtype=f64)
    Mnn = wp.types.matrix(shape=(n, n), dtype=f64)
    M3n3 = wp.types.matrix(shape=(3 * n, 3), dtype=f64)
    M6n = wp.types.matrix(shape=(6, n), dtype=f64)
    module = f"fdcc_batched.warp_chain_n{n}"

    @wp.func(name=f"fdcc_chain_forward_n{n}", module=module)
    def forward(q: Vn, chain: ChainData):
        one = f64(1.0)
        R = wp.identity(n=3, dtype=f64)
        p = wp.vec3d()
        Z = Mn3()
        V = Mn3()
        Hb = Mn3()
        Ibar = M3n3()
        for i in range(wp.static(n)):
            a = chain.axis[i]
            c = wp.cos(q[i])
            s = wp.sin(q[i])
            t = one - c
            Rq = wp.mat33d(
                c + a[0] * a[0] * t, a[0] * a[1] * t - a[2] * s, a[0] * a[2] * t + a[1] * s,
                a[1] * a[0] * t + a[2] * s, c + a[1] * a[1] * t, a[1] * a[2] * t - a[0] * s,
                a[2] * a[0] * t - a[1] * s, a[2] * a[1] * t + a[0] * s, c + a[2] * a[2] * t,
            )
            p = p + R * chain.origin_p[i]
            R = R * chain.origin_R[i] * Rq
            z = R * a
            v = wp.cross(p, z)
            m = chain.mass[i]
            ci = p + R * chain.com[i]
            Ii = R * chain.inertia[i] * wp.transpose(R) + m * (
                wp.dot(ci, ci) * wp.identity(n=3, dtype=f64) - wp.outer(ci, ci))
            for k in range(3):
                Z[i, k] = z[k]
                V[i, k] = v[k]
                Hb[i, k] = m * ci[k]
                for l in range(3):
                    Ibar[3 * i + k, l] = Ii[k, l]
        return R * chain.ee_R, p + R * chain.ee_p, Z, V, Hb, Ibar

    @wp.func(name=f"fdcc_chain_crba_n{n}", module=module)
    def crba(Z: Mn3, V: Mn3, Hb: Mn3, Ibar: M3n3, chain: ChainData):
        # composite inertia of bodies j..n-1 applied to S_j = (z_j, v_j) gives F_j; H_ij = S_i . F_j (i <= j)
        H = Mnn()
        M = f64(0.0)
        hc = wp.vec3d()
        Ic = wp.mat33d()
        for jj in range(wp.static(n)):
            j = wp.static(n - 1) - jj
            M = M + chain.mass[j]
            hc = hc + wp.vec3d(Hb[j, 0], Hb[j, 1], Hb[j, 2])
            Ic = Ic + wp.mat33d(
                Ibar[3 * j, 0], Ibar[3 * j, 1], Ibar[3 * j, 2],
                Ibar[3 * j + 1, 0], Ibar[3 * j + 1, 1], Ibar[3 * j + 1, 2],
                Ibar[3 * j + 2, 0], Ibar[3 * j + 2, 1], Ibar[3 * j + 2, 2],
            )
            zj = wp.vec3d(Z[j, 0], Z[j, 1], Z[j, 2])
            vj = wp.vec3d(V[j, 0], V[j, 1], V[j, 2])
            L = Ic * zj + wp.cross(hc, vj)
            P = M * vj + wp.cross(zj, hc)
            for i in range(wp.static(n)):
                if i <= j:
                    hij = Z[i, 0] * L[0] + Z[i, 1] * L[1] + Z[i, 2] * L[2] + V[i, 0] * P[0] + V[i, 1] * P[1] + V[i, 2] * P[2]
                    H[i, j] = hij
                    H[j, i] = hij
        return H

    @wp.func(name=f"fdcc_chain_jacobian_n{n}", module=module)
    def jacobian(Z: Mn3, V: Mn3, p: wp.vec3d):
        J = M6n()
        for i in range(wp.static(n)):
            zi = wp.vec3d(Z[i, 0], Z[i, 1], Z[i, 2])
            jl = wp.cross(zi, p) + wp.vec3d(V[i, 0], V[i, 1], V[i, 2])
            for k in range(3):
                J[k, i] = jl[k]
                J[3 + k, i] = zi[k]
        return J

    @wp.func(name=f"fdcc_chain_cholesky_n{n}", module=module)
    def cholesky(H: Mnn):
        C = Mnn()
        ok = int(1)
        for j in range(wp.static(n)):
            d = H[j, j]
            for k in range(wp.static(n)):
                if k < j:
                    d = d - C[j, k] * C[j, k]
            if not (d > f64(0.0)):
                ok = 0
                d = f64(1.0)
            cjj = wp.sqrt(d)
            C[j, j] = cjj
            for i in range(wp.static(n)):
                if i > j:
                    s = H[i, j]
                    for k in range(wp.static(n)):
                        if k < j:
                            s = s - C[i, k] * C[j, k]
                    C[i, j] = s / cjj
        return C, ok

    @wp.func(name=f"fdcc_chain_cholesky_solve_n{n}", module=module)
    def cholesky_solve(C: Mnn, b: Vn):
        y = Vn()
        for i in range(wp.static(n)):
            yi = b[i]
            for k in range(wp.static(n)):
                if k < i:
                    yi = yi - C[i, k] * y[k]
            y[i] = yi / C[i, i]
        x = Vn()
        for ii in range(wp.static(n)):
            i = wp.static(n - 1) - ii
            xi = y[i]
            for k in range(wp.static(n)):
                if k > i:
                    xi = xi - C[k, i] * x[k]
            x[i] = xi / C[i, i]
        return x

    return SimpleNamespace(Vn=Vn, Mn3=Mn3, Mnn=Mnn, M3n3=M3n3, M6n=M6n, forward=forward, crba=crba,
                           jacobian=jacobian, cholesky=cholesky, cholesky_solve=cholesky_solve)
