"""Batched solves of symmetric positive definite systems ``H x = b`` by Cholesky factorisation (eq. 4.3's ``H^-1``).

Two back ends compute the same factorisation. ``torch`` (batched LAPACK) is differentiable, takes any float
dtype and matrix right-hand sides; the mappings and :meth:`~fdcc_batched.robot.Robot.forward_dynamics` use it.
``warp`` runs one Warp thread per matrix on the ``cholesky`` / ``cholesky_solve`` functions of
:mod:`fdcc_batched.warp_chain` (the ones the fused kernels use, so the per-thread Cholesky exists once): torch's
batched LAPACK Cholesky pays a thread-pool hand-off per call (10-20 ms for one 6x6 matrix on a loaded 2-core
machine) and ~0.45 µs per matrix at B = 4096, which the controller's torch reference path cannot afford each
internal iteration; one thread per matrix costs a fraction of that and runs unchanged on a GPU.
"""

from __future__ import annotations

import functools
from typing import Literal

import torch
import warp as wp

from .warp_chain import chain_funcs

f64 = wp.float64


@functools.cache
def _warp_kernel(n: int) -> wp.Kernel:
    """Kernel solving one ``n x n`` system per thread; ``ok[t] = 0`` where ``H[t]`` is not positive definite."""
    c = chain_funcs(n)

    def solve_spd_kernel(H: wp.array3d(dtype=f64), b: wp.array2d(dtype=f64), x: wp.array2d(dtype=f64),
                         ok: wp.array(dtype=wp.int32)):
        t = wp.tid()
        Ht = c.Mnn()
        bt = c.Vn()
        for i in range(wp.static(n)):
            bt[i] = b[t, i]
            for j in range(wp.static(n)):
                Ht[i, j] = H[t, i, j]
        C, good = c.cholesky(Ht)
        xt = c.cholesky_solve(C, bt)
        for i in range(wp.static(n)):
            x[t, i] = xt[i]
        ok[t] = good

    key = f"fdcc_solve_spd_n{n}"
    return wp.Kernel(solve_spd_kernel, key=key, module=wp.get_module(f"fdcc_batched.spd.{key}"))


def _solve_warp(H: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``x`` ``(B, n)`` and the per-matrix success flag ``(B,)`` bool of the Warp back end."""
    if H.dtype != torch.float64 or b.dtype != torch.float64:
        raise TypeError(f"solve_spd(backend='warp') needs float64 H and rhs, got {H.dtype} and {b.dtype}")
    if b.ndim != 2:
        raise ValueError(f"solve_spd(backend='warp') needs a (B, n) rhs, got shape {tuple(b.shape)}")
    wp.init()  # from_torch needs the runtime, which a caller outside the fused kernels may not have started
    B, n = b.shape
    x = torch.empty_like(b)
    ok = torch.empty(B, dtype=torch.int32, device=b.device)
    dev = "cpu" if b.device.type == "cpu" else f"cuda:{b.device.index or 0}"
    wp.launch(_warp_kernel(n), dim=B, inputs=[wp.from_torch(H.contiguous()), wp.from_torch(b.contiguous())],
              outputs=[wp.from_torch(x), wp.from_torch(ok)], device=dev)
    return x, ok != 0


def solve_spd(H: torch.Tensor, rhs: torch.Tensor, backend: Literal["torch", "warp"] = "torch") -> torch.Tensor:
    """Solve ``H x = rhs`` for symmetric positive definite ``H`` by a batched Cholesky factorisation.

    Only the lower triangle of ``H`` is read.

    Args:
        H: ``(B, n, n)`` symmetric positive definite.
        rhs: ``(B, n)``, or ``(B, n, k)`` with the ``torch`` back end.
        backend: ``"torch"`` (LAPACK; differentiable, any float dtype) or ``"warp"`` (one Warp thread per
            matrix; float64, vector ``rhs``, no gradient; see the module docstring for why it exists).

    Returns:
        ``x`` with the shape of ``rhs``.

    Raises:
        ValueError: ``H`` is not positive definite for some batch element, or the shapes do not match.
        TypeError: the ``warp`` back end got a dtype other than float64.
    """
    if H.ndim != 3 or H.shape[-1] != H.shape[-2] or rhs.shape[:2] != H.shape[:2]:
        raise ValueError(f"solve_spd needs H (B, n, n) and rhs (B, n) or (B, n, k), got {tuple(H.shape)} and "
                         f"{tuple(rhs.shape)}")
    if backend == "warp":
        x, ok = _solve_warp(H, rhs)
        _check_factorised(ok)
        return x
    if backend != "torch":
        raise ValueError(f"solve_spd backend must be 'torch' or 'warp', got {backend!r}")
    L, info = torch.linalg.cholesky_ex(H)
    _check_factorised(info == 0)
    vec = rhs.ndim == H.ndim - 1
    x = torch.cholesky_solve(rhs[..., None] if vec else rhs, L)
    return x[..., 0] if vec else x


def _check_factorised(ok: torch.Tensor) -> None:
    """Raise naming the first batch element whose ``H`` was not positive definite (``ok`` ``(B,)`` bool)."""
    if not bool(ok.all()):
        bad = int(torch.nonzero(~ok)[0, 0])
        raise ValueError(f"H is not positive definite (first failing batch index {bad})")
