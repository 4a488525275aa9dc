"""Per-feature standardisation over the training set (section 3.3.3, "Training Data Composition")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

#: A feature whose spread over the training set is below this is constant there (e.g. ``qw ≡ 1`` for a
#: translation-only task); it is centred but not scaled, so it cannot blow up to ±inf at inference.
MIN_STD = 1e-8


@dataclass(frozen=True)
class Standardiser:
    """Affine map ``z = (a - mean) / std`` per feature; ``mean`` and ``std`` have shape ``(D,)``."""

    mean: np.ndarray
    std: np.ndarray

    @staticmethod
    def fit(rows: np.ndarray) -> Standardiser:
        """Statistics of ``rows (n, D)`` per column; constant columns get ``std = 1``."""
        rows = np.asarray(rows, dtype=np.float64)
        if rows.ndim != 2 or rows.shape[0] < 2:
            raise ValueError(f"expected at least two rows of shape (n, D) to fit a standardiser; got {rows.shape}")
        if not np.isfinite(rows).all():
            raise ValueError("cannot fit a standardiser on non-finite data")
        std = rows.std(axis=0)
        return Standardiser(mean=rows.mean(axis=0), std=np.where(std < MIN_STD, 1.0, std))

    def apply(self, a: np.ndarray) -> np.ndarray:
        """Standardise ``a (..., D)``."""
        return (a - self.mean) / self.std

    def invert(self, z: np.ndarray) -> np.ndarray:
        """Undo :meth:`apply` on ``z (..., D)``."""
        return z * self.std + self.mean

    def select(self, columns: np.ndarray) -> Standardiser:
        """The standardiser of a column subset."""
        return Standardiser(mean=self.mean[columns], std=self.std[columns])

    def tensors(self, device: torch.device | str, dtype: torch.dtype = torch.float32) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean, std)`` as tensors of shape ``(D,)`` on ``device``."""
        return (
            torch.as_tensor(self.mean, dtype=dtype, device=device),
            torch.as_tensor(self.std, dtype=dtype, device=device),
        )
