"""Mixture density, NLL and sampling of the MDN head (eq. 3.13–3.19, section 3.3.5)."""

import math

import pytest
import torch

from skill_model.mdn import MDNHead, MixtureParams, mixture_log_prob, mixture_mean, mixture_nll, sample_mixture


def _hand_density(alpha, mu, sigma, y):
    """Eq. (3.13)–(3.14) written out literally with Python floats."""
    c = len(y)
    total = 0.0
    for a, m, s in zip(alpha, mu, sigma):
        sq = sum((yi - mi) ** 2 for yi, mi in zip(y, m))
        total += a / ((2 * math.pi) ** (c / 2) * s**c) * math.exp(-sq / (2 * s**2))
    return total


def _params(alpha, mu, sigma, dtype=torch.float64):
    return MixtureParams(
        log_alpha=torch.tensor([alpha], dtype=dtype).log(),
        mu=torch.tensor([mu], dtype=dtype),
        sigma=torch.tensor([sigma], dtype=dtype),
    )


def test_nll_equals_hand_computed_mixture_density():
    alpha = [0.3, 0.7]
    mu = [[0.1, -0.2, 0.0, 0.5, 1.0, -1.0], [1.0, 1.0, 0.5, 0.0, -0.5, 0.2]]
    sigma = [0.5, 1.3]
    y = [0.3, 0.1, -0.1, 0.4, 0.6, -0.5]
    expected = -math.log(_hand_density(alpha, mu, sigma, y))
    got = mixture_nll(_params(alpha, mu, sigma), torch.tensor([y], dtype=torch.float64)).item()
    assert got == pytest.approx(expected, rel=1e-12)


def test_nll_stays_finite_where_the_plain_density_underflows():
    alpha, mu, sigma = [0.5, 0.5], [[0.0] * 6, [1.0] * 6], [0.01, 0.02]
    y = [3.0] * 6
    assert _hand_density(alpha, mu, sigma, y) == 0.0  # the naive product form gives ln 0
    # dominant term by hand: component 2 is nearer; ln α2 φ2 + ln(1 + α1 φ1 / α2 φ2) with the second ≈ 0
    sq2 = 6 * 2.0**2
    log_term2 = math.log(0.5) - 3 * math.log(2 * math.pi) - 6 * math.log(0.02) - sq2 / (2 * 0.02**2)
    got = mixture_log_prob(_params(alpha, mu, sigma), torch.tensor([y], dtype=torch.float64)).item()
    assert math.isfinite(got)
    assert got == pytest.approx(log_term2, rel=1e-12)


def test_head_outputs_valid_mixture_and_gradient_reaches_every_weight():
    torch.manual_seed(0)
    head = MDNHead(n_in=10, k=3, c=6, sigma_floor=1e-3)
    enc = torch.randn(5, 10)
    p = head(enc)
    assert p.log_alpha.shape == (5, 3) and p.mu.shape == (5, 3, 6) and p.sigma.shape == (5, 3)
    torch.testing.assert_close(p.alpha.sum(-1), torch.ones(5))
    assert (p.sigma >= 1e-3).all()
    mixture_nll(p, torch.randn(5, 6)).backward()
    assert head.linear.weight.grad is not None and head.linear.weight.grad.abs().gt(0).all()


def test_sampling_statistics_match_the_mixture():
    alpha = torch.tensor([0.2, 0.5, 0.3])
    mu = torch.tensor([[-2.0, 0.0, 1.0, 0.0, 0.0, 3.0], [1.0, 1.0, -1.0, 0.5, 0.0, 0.0], [0.0, -3.0, 0.0, 0.0, 2.0, 1.0]])
    sigma = torch.tensor([0.3, 0.6, 1.0])
    n = 200_000
    p = MixtureParams(alpha.log().expand(n, 3), mu.expand(n, 3, 6), sigma.expand(n, 3))
    g = torch.Generator().manual_seed(1)
    draws = sample_mixture(p, g)
    mean = (alpha[:, None] * mu).sum(0)
    second = (alpha[:, None] * (sigma[:, None] ** 2 + mu**2)).sum(0)
    var = second - mean**2
    torch.testing.assert_close(draws.mean(0), mean, atol=0.02, rtol=0)
    torch.testing.assert_close(draws.var(0), var, rtol=0.02, atol=0.01)
    torch.testing.assert_close(mixture_mean(MixtureParams(p.log_alpha[:1], p.mu[:1], p.sigma[:1]))[0], mean)
    # low-noise sampling shrinks only the within-kernel spread
    low = sample_mixture(p, g, noise_scale=0.0)
    assert set(map(tuple, low.unique(dim=0).tolist())) == set(map(tuple, mu.tolist()))
    freq = torch.stack([(low == m).all(-1).float().mean() for m in mu])
    torch.testing.assert_close(freq, alpha, atol=0.01, rtol=0)


def test_label_shape_is_checked():
    p = _params([1.0], [[0.0] * 6], [1.0])
    with pytest.raises(ValueError, match=r"shape \(B, c\)"):
        mixture_nll(p, torch.zeros(1, 5, dtype=torch.float64))
