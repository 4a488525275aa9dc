"""Mixture Density Network output layer and its density (thesis eq. 3.13–3.19).

All quantities live in the *standardised* label space: the label ``ŷ_t = f_h_{t+1}`` is standardised with
the training-set statistics of ``f_h`` before the loss, and predictions are un-standardised afterwards
(see :class:`skill_model.model.SkillModel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class MixtureParams:
    """An isotropic Gaussian mixture per batch element.

    ``log_alpha (B, k)`` log mixing weights (log of eq. 3.16), ``mu (B, k, c)`` centres (eq. 3.17),
    ``sigma (B, k)`` scales (eq. 3.18). A deterministic head is the special case ``k = 1, sigma = 0``.
    """

    log_alpha: torch.Tensor
    mu: torch.Tensor
    sigma: torch.Tensor

    @property
    def alpha(self) -> torch.Tensor:
        """Mixing weights ``α (B, k)``, summing to 1."""
        return self.log_alpha.exp()


def mixture_log_prob(params: MixtureParams, y: torch.Tensor) -> torch.Tensor:
    """``ln p(y)`` of eq. (3.13) with the isotropic kernels of eq. (3.14), for ``y (B, c)`` -> ``(B,)``.

    Computed as ``logsumexp_i(ln α_i + ln φ_i)`` so that labels far from every centre give a large but
    finite value instead of ``ln 0`` (multiplying densities underflows within the first batches).
    """
    if y.shape != (params.mu.shape[0], params.mu.shape[2]):
        raise ValueError(f"label must have shape (B, c) = {(params.mu.shape[0], params.mu.shape[2])}; got {tuple(y.shape)}")
    c = y.shape[-1]
    sq_dist = (y.unsqueeze(1) - params.mu).square().sum(-1)
    log_phi = -0.5 * c * math.log(2 * math.pi) - c * params.sigma.log() - sq_dist / (2 * params.sigma.square())
    return torch.logsumexp(params.log_alpha + log_phi, dim=-1)


def mixture_nll(params: MixtureParams, y: torch.Tensor) -> torch.Tensor:
    """Mean negative log-likelihood over the batch, eq. (3.19); ``y (B, c)`` -> scalar."""
    return -mixture_log_prob(params, y).mean()


def mixture_mean(params: MixtureParams) -> torch.Tensor:
    """Least-squares estimate ``Σ_i α_i μ_i`` (section 3.3.5), ``(B, c)``."""
    return (params.alpha.unsqueeze(-1) * params.mu).sum(1)


def sample_mixture(
    params: MixtureParams, generator: torch.Generator | None = None, noise_scale: float = 1.0
) -> torch.Tensor:
    """Draw one ``(B, c)`` sample per batch element (section 3.3.5).

    (i) A component is picked by inverting the CDF of ``α`` at a uniform draw; (ii) a Gaussian draw with
    standard deviation ``noise_scale · σ_i`` is added to its centre (``noise_scale < 1``: low-noise sampling).
    """
    batch, k, c = params.mu.shape
    device = params.mu.device
    u = torch.rand(batch, 1, generator=generator, device=device, dtype=params.mu.dtype)
    cdf = params.alpha.cumsum(-1)
    idx = (cdf < u).sum(-1).clamp_max(k - 1)
    rows = torch.arange(batch, device=device)
    eps = torch.randn(batch, c, generator=generator, device=device, dtype=params.mu.dtype)
    return params.mu[rows, idx] + (noise_scale * params.sigma[rows, idx]).unsqueeze(-1) * eps


class MDNHead(nn.Module):
    """Linear layer from the sequence encoding to ``(z^α, z^σ, z^μ)`` (eq. 3.15), then eq. (3.16)–(3.18).

    ``sigma = sigma_floor + exp(z^σ)``: with ``sigma_floor = 0`` this is exactly eq. (3.18); a small positive
    floor keeps ``ln σ`` bounded when a kernel collapses onto a repeated label. ``z^σ`` is clamped to
    ±``log_sigma_limit`` for the same reason. Eq. (3.15) has no bias; a bias is kept here (Keras' default
    for the Dense layer the thesis used) and is counted by :func:`skill_model.params.count_parameters`.
    """

    def __init__(self, n_in: int, k: int, c: int = 6, sigma_floor: float = 1e-3, log_sigma_limit: float = 10.0):
        super().__init__()
        if k < 1 or c < 1:
            raise ValueError(f"MDN needs k >= 1 kernels and c >= 1 output dims; got k={k}, c={c}")
        if sigma_floor < 0:
            raise ValueError(f"sigma_floor must be >= 0; got {sigma_floor}")
        self.k, self.c = k, c
        self.sigma_floor = sigma_floor
        self.log_sigma_limit = log_sigma_limit
        self.linear = nn.Linear(n_in, k * (c + 2))

    def forward(self, encoding: torch.Tensor) -> MixtureParams:
        """``encoding (B, n_in)`` -> :class:`MixtureParams` with ``k`` kernels in ``c`` dimensions."""
        z = self.linear(encoding)
        z_alpha, z_sigma, z_mu = z.split([self.k, self.k, self.k * self.c], dim=-1)
        sigma = self.sigma_floor + z_sigma.clamp(-self.log_sigma_limit, self.log_sigma_limit).exp()
        return MixtureParams(
            log_alpha=torch.log_softmax(z_alpha, dim=-1),
            mu=z_mu.reshape(*z_mu.shape[:-1], self.k, self.c),
            sigma=sigma,
        )


class MeanHead(nn.Module):
    """Deterministic baseline head (section 3.3.2): a linear map to the wrench, trained with MSE.

    Returned as a one-kernel mixture with ``σ = 0`` so that inference code treats both heads alike.
    """

    def __init__(self, n_in: int, c: int = 6):
        super().__init__()
        self.k, self.c = 1, c
        self.linear = nn.Linear(n_in, c)

    def forward(self, encoding: torch.Tensor) -> MixtureParams:
        """``encoding (B, n_in)`` -> a degenerate :class:`MixtureParams` (``k = 1``, ``σ = 0``)."""
        mu = self.linear(encoding).unsqueeze(1)
        zeros = mu.new_zeros(mu.shape[0], 1)
        return MixtureParams(log_alpha=zeros, mu=mu, sigma=zeros)
