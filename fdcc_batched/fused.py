"""Fused FD mapping: one Warp thread per configuration computes FK, ``J``, the virtual ``H`` and ``H^-1 J^T f``.

The eager torch path (:class:`~fdcc_batched.robot.Robot`) launches dozens of small batched ops per step
and costs 10–19 µs per configuration; this kernel keeps the whole chain of a configuration in registers.
The chain is data (joint origins, axes, body inertias as arrays from the parsed URDF), so any serial
revolute robot works; only the DoF ``n`` is a compile-time constant (one kernel per ``n`` and output set).
It follows the same algorithm as :func:`~fdcc_batched.virtual_model.crba` in float64 and is tested
against the pytorch-kinematics reference path to 1e-10.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
import warp as wp

from .robot import Robot
from .virtual_model import BodyInertias, VirtualModel, virtual_body_inertias

f64 = wp.float64


@functools.cache
def _kernel(n: int, solve: bool, write_jh: bool):
    """Kernel for ``n`` joints; ``solve`` writes ``q_ddot``, ``write_jh`` writes ``T_B_E``, ``J`` and ``H``."""
    Mn3 = wp.types.matrix(shape=(n, 3), dtype=f64)
    Mnn = wp.types.matrix(shape=(n, n), dtype=f64)
    Vn = wp.types.vector(length=n, dtype=f64)
    M3n3 = wp.types.matrix(shape=(3 * n, 3), dtype=f64)

    def fd_chain(
        q: wp.array2d(dtype=f64),
        f: wp.array2d(dtype=f64),
        origin_R: wp.array(dtype=wp.mat33d),
        origin_p: wp.array(dtype=wp.vec3d),
        axis: wp.array(dtype=wp.vec3d),
        ee_R: wp.mat33d,
        ee_p: wp.vec3d,
        mass: wp.array(dtype=f64),
        com: wp.array(dtype=wp.vec3d),
        inertia: wp.array(dtype=wp.mat33d),
        qdd: wp.array2d(dtype=f64),
        T_out: wp.array(dtype=wp.mat44d),
        J_out: wp.array3d(dtype=f64),
        H_out: wp.array3d(dtype=f64),
    ):
        b = wp.tid()
        one = f64(1.0)
        R = wp.identity(n=3, dtype=f64)
        p = wp.vec3d()
        Z = Mn3()
        V = Mn3()
        Hb = Mn3()  # first moments m_i c_i
        Ibar = M3n3()  # rotational inertias about the base origin
        # forward pass: joint frames, axes z_i, motion axes (z_i, v_i = p_i x z_i), body inertias
        for i in range(wp.static(n)):
            a = axis[i]
            th = q[b, i]
            c = wp.cos(th)
            s = wp.sin(th)
            t = one - c
            Rq = wp.mat33d(
                c + a[0] * a[0] * t, a[0] * a[1] * t - a[2] * s, a[0] * a[2] * t + a[1] * s,
                a[1] * a[0] * t + a[2] * s, c + a[1] * a[1] * t, a[1] * a[2] * t - a[0] * s,
                a[2] * a[0] * t - a[1] * s, a[2] * a[1] * t + a[0] * s, c + a[2] * a[2] * t,
            )
            p = p + R * origin_p[i]
            R = R * origin_R[i] * Rq
            z = R * a
            v = wp.cross(p, z)
            m = mass[i]
            ci = p + R * com[i]
            Ii = R * inertia[i] * wp.transpose(R) + m * (wp.dot(ci, ci) * wp.identity(n=3, dtype=f64) - wp.outer(ci, ci))
            for k in range(3):
                Z[i, k] = z[k]
                V[i, k] = v[k]
                Hb[i, k] = m * ci[k]
                for l in range(3):
                    Ibar[3 * i + k, l] = Ii[k, l]
        p_e = p + R * ee_p
        # backward pass: composite inertias of bodies j..n-1 applied to S_j, H_ij = S_i . F_j (i <= j)
        H = Mnn()
        M = f64(0.0)
        hc = wp.vec3d()
        Ic = wp.mat33d()
        for jj in range(wp.static(n)):
            j = wp.static(n - 1) - jj
            M = M + mass[j]
            hj = wp.vec3d(Hb[j, 0], Hb[j, 1], Hb[j, 2])
            hc = hc + hj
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
        # J^T f with J_i = (z_i x p_e + v_i, z_i)
        tau = Vn()
        fl = wp.vec3d(f[b, 0], f[b, 1], f[b, 2])
        fa = wp.vec3d(f[b, 3], f[b, 4], f[b, 5])
        for i in range(wp.static(n)):
            zi = wp.vec3d(Z[i, 0], Z[i, 1], Z[i, 2])
            jl = wp.cross(zi, p_e) + wp.vec3d(V[i, 0], V[i, 1], V[i, 2])
            tau[i] = wp.dot(jl, fl) + wp.dot(zi, fa)
            if wp.static(write_jh):
                for k in range(3):
                    J_out[b, k, i] = jl[k]
                    J_out[b, 3 + k, i] = zi[k]
        if wp.static(write_jh):
            Re = R * ee_R
            T_out[b] = wp.mat44d(
                Re[0, 0], Re[0, 1], Re[0, 2], p_e[0],
                Re[1, 0], Re[1, 1], Re[1, 2], p_e[1],
                Re[2, 0], Re[2, 1], Re[2, 2], p_e[2],
                f64(0.0), f64(0.0), f64(0.0), one,
            )
            for i in range(wp.static(n)):
                for j in range(wp.static(n)):
                    H_out[b, i, j] = H[i, j]
        if wp.static(solve):
            # Cholesky H = C C^T, then C y = tau, C^T x = y
            C = Mnn()
            for j in range(wp.static(n)):
                d = H[j, j]
                for k in range(wp.static(n)):
                    if k < j:
                        d = d - C[j, k] * C[j, k]
                cjj = wp.sqrt(d)
                C[j, j] = cjj
                for i in range(wp.static(n)):
                    if i > j:
                        sij = H[i, j]
                        for k in range(wp.static(n)):
                            if k < j:
                                sij = sij - C[i, k] * C[j, k]
                        C[i, j] = sij / cjj
            y = Vn()
            for i in range(wp.static(n)):
                yi = tau[i]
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
            for i in range(wp.static(n)):
                qdd[b, i] = x[i]

    key = f"fdcc_fd_n{n}_s{int(solve)}_w{int(write_jh)}"
    return wp.Kernel(fd_chain, key=key, module=wp.get_module(f"fdcc_batched.fused.{key}"))


def _wp_device(device: torch.device) -> str:
    return "cpu" if device.type == "cpu" else f"cuda:{device.index or 0}"


class FusedFD:
    """The FD mapping of one robot and virtual model as a single Warp kernel launch.

    Args:
        robot: a float64 :class:`~fdcc_batched.robot.Robot`; its device is used for the kernel.
        model: the virtual model (``gamma``, ``m_e``, ``ip_e``), or ``bodies`` for arbitrary inertias.
    """

    def __init__(self, robot: Robot, model: VirtualModel | None = None, bodies: BodyInertias | None = None):
        if robot.dtype != torch.float64:
            raise TypeError(f"FusedFD needs a float64 robot, got {robot.dtype}")
        if (model is None) == (bodies is None):
            raise ValueError("pass exactly one of model (a VirtualModel) or bodies (BodyInertias)")
        wp.init()
        self.robot = robot
        self.model = model
        self.bodies = bodies if bodies is not None else virtual_body_inertias(robot.spec, model)
        self.device = robot.device
        self._wp_device = _wp_device(self.device)
        spec = robot.spec
        dev = self._wp_device
        self._origin_R = wp.array(np.ascontiguousarray(spec.origins[:, :3, :3]), dtype=wp.mat33d, device=dev)
        self._origin_p = wp.array(np.ascontiguousarray(spec.origins[:, :3, 3]), dtype=wp.vec3d, device=dev)
        self._axis = wp.array(spec.axes, dtype=wp.vec3d, device=dev)
        self._ee_R = wp.mat33d(*spec.T_n_E[:3, :3].reshape(-1).tolist())
        self._ee_p = wp.vec3d(*spec.T_n_E[:3, 3].tolist())
        self._mass = wp.array(self.bodies.mass, dtype=wp.float64, device=dev)
        self._com = wp.array(self.bodies.com, dtype=wp.vec3d, device=dev)
        self._inertia = wp.array(self.bodies.inertia, dtype=wp.mat33d, device=dev)
        n = spec.dof
        self._empty2 = wp.empty((0, n), dtype=wp.float64, device=dev)
        self._empty_T = wp.empty(0, dtype=wp.mat44d, device=dev)
        self._empty3 = wp.empty((0, 1, 1), dtype=wp.float64, device=dev)

    def _launch(self, q: torch.Tensor, f: torch.Tensor, solve: bool, write_jh: bool, outputs: dict) -> None:
        n = self.robot.dof
        B = q.shape[0]
        wp_q = wp.from_torch(q.contiguous(), dtype=wp.float64)
        wp_f = wp.from_torch(f.contiguous(), dtype=wp.float64)
        qdd = wp.from_torch(outputs["qdd"], dtype=wp.float64) if solve else self._empty2
        T = wp.from_torch(outputs["T"], dtype=wp.mat44d) if write_jh else self._empty_T
        J = wp.from_torch(outputs["J"], dtype=wp.float64) if write_jh else self._empty3
        H = wp.from_torch(outputs["H"], dtype=wp.float64) if write_jh else self._empty3
        wp.launch(
            _kernel(n, solve, write_jh),
            dim=B,
            inputs=[wp_q, wp_f, self._origin_R, self._origin_p, self._axis, self._ee_R, self._ee_p, self._mass,
                    self._com, self._inertia],
            outputs=[qdd, T, J, H],
            device=self._wp_device,
        )

    def joint_acceleration(self, q: torch.Tensor, f: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        """``q_ddot = H^-1 J^T f`` ``(B, n)`` (eq. 4.3) for ``q`` ``(B, n)`` and ``f`` ``(B, 6)``; not differentiable.

        ``out`` ``(B, n)`` float64 is filled in place if given (no allocation on the hot path).
        """
        self.robot.check_q(q)
        self.robot.check_wrench(f, q.shape[0])
        if out is None:
            out = torch.empty(q.shape, dtype=torch.float64, device=self.device)
        elif out.shape != q.shape or out.dtype != torch.float64 or out.device != self.device:
            raise ValueError(f"out must be a float64 {tuple(q.shape)} tensor on {self.device}, got "
                             f"{out.dtype} {tuple(out.shape)} on {out.device}")
        self._launch(q, f, solve=True, write_jh=False, outputs={"qdd": out})
        return out

    def kinematics_and_inertia(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``T_B_E`` ``(B, 4, 4)``, ``J`` ``(B, 6, n)`` and virtual ``H`` ``(B, n, n)`` at ``q`` ``(B, n)``."""
        self.robot.check_q(q)
        B, n = q.shape
        kw = dict(dtype=torch.float64, device=self.device)
        outputs = {"T": torch.empty(B, 4, 4, **kw), "J": torch.empty(B, 6, n, **kw), "H": torch.empty(B, n, n, **kw)}
        self._launch(q, torch.zeros(B, 6, **kw), solve=False, write_jh=True, outputs=outputs)
        return outputs["T"], outputs["J"], outputs["H"]
