"""Fused FD mapping: one Warp thread per configuration computes FK, ``J``, the virtual ``H`` and ``H^-1 J^T f``.

The eager torch path (:class:`~fdcc_batched.robot.Robot`) launches dozens of small batched ops per step
and costs 10–19 µs per configuration; this kernel keeps the whole chain of a configuration in registers.
The kernel is assembled from the per-thread functions of :mod:`fdcc_batched.warp_chain` (forward pass, CRBA,
Jacobian, Cholesky), which the fused control cycle shares. The chain is data
(:class:`~fdcc_batched.warp_chain.ChainData` from the parsed URDF), so any serial revolute robot works; only
the DoF ``n`` is a compile-time constant (one kernel per ``n`` and output set). It follows the same algorithm as :func:`~fdcc_batched.virtual_model.crba`
in float64 and is tested against the pytorch-kinematics reference path to 1e-10.
"""

from __future__ import annotations

import functools

import torch
import warp as wp

from .robot import Robot
from .virtual_model import BodyInertias, VirtualModel, virtual_body_inertias
from .warp_chain import ChainData, chain_data, chain_funcs

f64 = wp.float64


@functools.cache
def _kernel(n: int, solve: bool, write_jh: bool):
    """Kernel for ``n`` joints; ``solve`` writes ``q_ddot``, ``write_jh`` writes ``T_B_E``, ``J`` and ``H``."""
    c = chain_funcs(n)
    Vn = c.Vn

    def fd_chain(
        chain: ChainData,
        q: wp.array2d(dtype=f64),
        f: wp.array2d(dtype=f64),
        qdd: wp.array2d(dtype=f64),
        T_out: wp.array(dtype=wp.mat44d),
        J_out: wp.array3d(dtype=f64),
        H_out: wp.array3d(dtype=f64),
    ):
        b = wp.tid()
        qb = Vn()
        for i in range(wp.static(n)):
            qb[i] = q[b, i]
        R_E, p_E, Z, V, Hb, Ibar = c.forward(qb, chain)
        H = c.crba(Z, V, Hb, Ibar, chain)
        J = c.jacobian(Z, V, p_E)
        if wp.static(write_jh):
            T_out[b] = wp.mat44d(
                R_E[0, 0], R_E[0, 1], R_E[0, 2], p_E[0],
                R_E[1, 0], R_E[1, 1], R_E[1, 2], p_E[1],
                R_E[2, 0], R_E[2, 1], R_E[2, 2], p_E[2],
                f64(0.0), f64(0.0), f64(0.0), f64(1.0),
            )
            for i in range(wp.static(n)):
                for k in range(6):
                    J_out[b, k, i] = J[k, i]
                for j in range(wp.static(n)):
                    H_out[b, i, j] = H[i, j]
        if wp.static(solve):
            fb = wp.spatial_vectord()
            for k in range(6):
                fb[k] = f[b, k]
            C, ok = c.cholesky(H)
            x = c.cholesky_solve(C, wp.transpose(J) * fb)
            for i in range(wp.static(n)):
                qdd[b, i] = x[i]
                # H not positive definite: no acceleration exists, say so instead of a made-up one
                if ok == 0:
                    qdd[b, i] = f64(wp.nan)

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
        self._chain = chain_data(robot, self.bodies, self._wp_device)
        dev = self._wp_device
        self._empty2 = wp.empty((0, robot.dof), dtype=wp.float64, device=dev)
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
            inputs=[self._chain, wp_q, wp_f],
            outputs=[qdd, T, J, H],
            device=self._wp_device,
        )

    def joint_acceleration(self, q: torch.Tensor, f: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        """``q_ddot = H^-1 J^T f`` ``(B, n)`` (eq. 4.3) for ``q`` ``(B, n)`` and ``f`` ``(B, 6)``; not differentiable.

        ``out`` ``(B, n)`` float64 is filled in place if given (no allocation on the hot path). Rows whose ``H``
        is not positive definite (possible only with arbitrary ``bodies``) are NaN.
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
