"""Batched SPD solve ``H x = b`` by a per-thread Cholesky factorisation in Warp.

torch's batched LAPACK Cholesky pays a thread-pool hand-off per call (10-20 ms for one 6x6 matrix on a
loaded 2-core machine) and ~0.45 µs per matrix at B = 4096; one Warp thread per matrix costs a fraction of
that and runs unchanged on a GPU.
"""

from __future__ import annotations

import functools

import torch
import warp as wp

f64 = wp.float64


@functools.cache
def _kernel(n: int):
    Mnn = wp.types.matrix(shape=(n, n), dtype=f64)
    Vn = wp.types.vector(length=n, dtype=f64)

    def spd_solve(H: wp.array3d(dtype=f64), b: wp.array2d(dtype=f64), x: wp.array2d(dtype=f64),
                  ok: wp.array(dtype=wp.int32)):
        t = wp.tid()
        C = Mnn()
        good = int(1)
        for j in range(wp.static(n)):
            d = H[t, j, j]
            for k in range(wp.static(n)):
                if k < j:
                    d = d - C[j, k] * C[j, k]
            if d <= f64(0.0):
                good = 0
                d = f64(1.0)
            cjj = wp.sqrt(d)
            C[j, j] = cjj
            for i in range(wp.static(n)):
                if i > j:
                    s = H[t, i, j]
                    for k in range(wp.static(n)):
                        if k < j:
                            s = s - C[i, k] * C[j, k]
                    C[i, j] = s / cjj
        y = Vn()
        for i in range(wp.static(n)):
            yi = b[t, i]
            for k in range(wp.static(n)):
                if k < i:
                    yi = yi - C[i, k] * y[k]
            y[i] = yi / C[i, i]
        for ii in range(wp.static(n)):
            i = wp.static(n - 1) - ii
            xi = y[i]
            for k in range(wp.static(n)):
                if k > i:
                    xi = xi - C[k, i] * x[t, k]
            x[t, i] = xi / C[i, i]
        ok[t] = good

    key = f"fdcc_control_spd_solve_n{n}"
    return wp.Kernel(spd_solve, key=key, module=wp.get_module(f"fdcc_batched.control.solve.{key}"))


def spd_solve(H: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``x = H^-1 b`` ``(B, n)`` for SPD ``H`` ``(B, n, n)`` and ``b`` ``(B, n)``, float64, any device.

    Raises:
        ValueError: wrong dtype/shape, or ``H`` not positive definite for some batch element.
    """
    if H.dtype != torch.float64 or b.dtype != torch.float64:
        raise TypeError(f"spd_solve needs float64 H and b, got {H.dtype} and {b.dtype}")
    B, n = b.shape
    if H.shape != (B, n, n):
        raise ValueError(f"H must have shape ({B}, {n}, {n}) for b {tuple(b.shape)}, got {tuple(H.shape)}")
    x = torch.empty_like(b)
    ok = torch.empty(B, dtype=torch.int32, device=b.device)
    dev = "cpu" if b.device.type == "cpu" else f"cuda:{b.device.index or 0}"
    wp.launch(_kernel(n), dim=B, inputs=[wp.from_torch(H.contiguous()), wp.from_torch(b.contiguous())],
              outputs=[wp.from_torch(x), wp.from_torch(ok)], device=dev)
    if not bool(ok.all()):
        bad = int(torch.nonzero(ok == 0)[0, 0])
        raise ValueError(f"H is not positive definite (first failing batch index {bad})")
    return x
