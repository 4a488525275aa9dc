"""Stateful, batched, zero-order-hold inference (section 3.3.5)."""

import numpy as np
import pytest
import torch

from skill_model.checkpoint import model_payload, save_checkpoint
from skill_model.mdn import mixture_mean
from skill_model.model import ModelConfig
from skill_model.policy import SkillPolicy
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model


@pytest.fixture(scope="module")
def demos():
    return synthetic_demos(3, seed=0, min_steps=60, max_steps=80)


def _model(demos, cell="lstm", **kw):
    return build_model(ModelConfig(cell=cell, units=7, k=3, **kw), demos, seed=1).eval()


def _inputs(b, t, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(t, b, 7, generator=g) * 0.01
    x[..., 3] += 1.0  # poses near the goal: unit quaternions, as the simulator reports them
    x[..., 3:] = x[..., 3:] / x[..., 3:].norm(dim=-1, keepdim=True)
    return x, torch.randn(t, b, 6, generator=g) * 0.01, torch.randn(t, b, 6, generator=g)


@pytest.mark.parametrize("cell", ["lstm", "gru", "mlp"])
def test_batched_policy_equals_single_world_policies(demos, cell):
    model = _model(demos, cell)
    x, xd, f = _inputs(3, 12)
    batched = SkillPolicy(model, 3, mode="mean")
    singles = [SkillPolicy(model, 1, mode="mean") for _ in range(3)]
    for t in range(12):
        out = batched.act(x[t], xd[t], f[t])
        ref = torch.cat([p.act(x[t, i : i + 1], xd[t, i : i + 1], f[t, i : i + 1]) for i, p in enumerate(singles)])
        torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-6)


def test_stepwise_state_matches_the_unrolled_training_forward(demos):
    """Carrying (h, c) step by step is the same computation as BPTT's unrolled sequence (Fig. 3.17)."""
    model = _model(demos)
    x, xd, f = _inputs(4, 9)
    policy = SkillPolicy(model, 4, mode="mean")
    for t in range(9):
        out = policy.act(x[t], xd[t], f[t])
    seq = model.standardise_inputs(torch.cat([x, xd, f], -1).transpose(0, 1))
    with torch.no_grad():
        params, _ = model(seq)
    expected = model.wrench_from_standard((params.alpha[..., None] * params.mu).sum(1))
    torch.testing.assert_close(out, expected, rtol=1e-5, atol=1e-5)


def test_reset_mask_restarts_only_the_masked_worlds(demos):
    model = _model(demos)
    x, xd, f = _inputs(2, 10)
    policy = SkillPolicy(model, 2, mode="mean")
    for t in range(5):
        policy.act(x[t], xd[t], f[t])
    fresh = SkillPolicy(model, 2, mode="mean")
    untouched = SkillPolicy(model, 2, mode="mean")
    for t in range(5):
        untouched.act(x[t], xd[t], f[t])
    policy.reset(torch.tensor([False, True]))
    for t in range(5, 10):
        out = policy.act(x[t], xd[t], f[t])
        torch.testing.assert_close(out[1], fresh.act(x[t], xd[t], f[t])[1], rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(out[0], untouched.act(x[t], xd[t], f[t])[0], rtol=1e-5, atol=1e-6)


def test_zero_order_hold_predicts_every_hold_frames_from_those_frames(demos):
    model = _model(demos)
    x, xd, f = _inputs(2, 12)
    held = SkillPolicy(model, 2, mode="mean", hold=4)
    every = SkillPolicy(model, 2, mode="mean", hold=1)
    outs = torch.stack([held.act(x[t], xd[t], f[t]) for t in range(12)])
    ticks = [every.act(x[t], xd[t], f[t]) for t in (0, 4, 8)]
    for j, t0 in enumerate((0, 4, 8)):
        for t in range(t0, t0 + 4):
            torch.testing.assert_close(outs[t], ticks[j], rtol=1e-5, atol=1e-6)
    # a world reset mid-hold predicts at once and then keeps its own phase
    held.reset(torch.tensor([True, False]))
    before = outs[-1]
    out = held.act(x[0], xd[0], f[0])  # frame 12: world 0 (reset) and world 1 (phase 0) are both due
    held.reset(torch.tensor([True, False]))
    out2 = held.act(x[1], xd[1], f[1])  # frame 13: only world 0 (reset again) is due
    out3 = held.act(x[2], xd[2], f[2])  # frame 14: nobody is due
    assert not torch.allclose(out[1], before[1])
    torch.testing.assert_close(out2[1], out[1])
    torch.testing.assert_close(out3, out2)


def test_sampling_modes_strength_and_seeding(demos):
    model = _model(demos)
    x, xd, f = (a[0, :1].expand(2000, -1).contiguous() for a in _inputs(1, 1))  # one state in 2000 worlds
    mean = SkillPolicy(model, 2000, mode="mean").act(x, xd, f)
    s1 = SkillPolicy(model, 2000, mode="sample", seed=3).act(x, xd, f)
    s2 = SkillPolicy(model, 2000, mode="sample", seed=3).act(x, xd, f)
    low = SkillPolicy(model, 2000, mode="low_noise", noise_scale=0.0, seed=3).act(x, xd, f)
    # the applied (scaled) wrench is fed back; the network must see it unscaled, as in training
    strong = SkillPolicy(model, 2000, mode="mean", strength=1.5).act(x, xd, 1.5 * f)
    torch.testing.assert_close(s1, s2)  # same seed, same draws
    torch.testing.assert_close(strong, 1.5 * mean)
    # sampling scatters around the least-squares estimate; noise-free sampling lands on kernel centres
    with torch.no_grad():
        params, _ = model(model.standardise_inputs(torch.cat([x, xd, f], -1)).unsqueeze(1))
    centres = model.wrench_from_standard(params.mu)  # (B, k, 6)
    dist = (low[:, None] - centres).norm(dim=-1).min(-1).values
    assert dist.max() < 1e-4
    alpha, sigma = params.alpha[0], params.sigma[0, :, None] * model.out_std  # σ in N / N m per dim
    var = (alpha[:, None] * (sigma**2 + centres[0] ** 2)).sum(0) - mean[0] ** 2
    torch.testing.assert_close(s1.mean(0), mean[0], atol=float(4 * (var / 2000).sqrt().max()), rtol=0)
    torch.testing.assert_close(s1.var(0), var, rtol=0.15, atol=1e-6)


def test_policy_from_checkpoint_and_input_errors(demos, tmp_path):
    model = _model(demos, features="x,x_dot")
    path = save_checkpoint(tmp_path / "m.pt", model_payload(model))
    policy = SkillPolicy.from_checkpoint(path, 2, mode="mean")
    x, xd, f = _inputs(2, 1)
    torch.testing.assert_close(policy.act(x[0], xd[0], f[0]), SkillPolicy(model, 2, mode="mean").act(x[0], xd[0], f[0]))
    with pytest.raises(ValueError, match=r"x_dot must be a tensor of shape \(2, 6\); got \(2, 7\)"):
        policy.act(x[0], x[0], f[0])
    with pytest.raises(ValueError, match="mask must be a bool tensor"):
        policy.reset(torch.tensor([1, 0]))
    with pytest.raises(ValueError, match="mode"):
        SkillPolicy(model, 2, mode="greedy")
    np.testing.assert_array_equal(policy.model.config.features, ("x", "x_dot"))


def test_a_padded_model_is_primed_like_its_training_windows(demos, tmp_path):
    """A fresh world's first prediction is the model's on [P rest rows of its pose, its first row], the window
    that training with start_padding P gives the demos' first step; a reset world is primed again."""
    pad = 4
    model = _model(demos, start_padding=pad)
    x, xd, f = _inputs(3, 12)

    def first_window(t):
        rest = torch.cat([x[t], torch.zeros(3, 12)], -1)[:, None].expand(-1, pad, -1)
        seq = torch.cat([rest, torch.cat([x[t], xd[t], f[t]], -1)[:, None]], 1)
        with torch.no_grad():
            params, _ = model(model.standardise_inputs(seq))
        return model.wrench_from_standard(mixture_mean(params))

    path = save_checkpoint(tmp_path / "padded.pt", model_payload(model))
    policy = SkillPolicy.from_checkpoint(path, 3, mode="mean")
    assert policy.model.config.start_padding == pad
    torch.testing.assert_close(policy.act(x[0], xd[0], f[0]), first_window(0), rtol=1e-5, atol=1e-5)
    unpadded = SkillPolicy(_model(demos), 3, mode="mean").act(x[0], xd[0], f[0])
    assert (unpadded - first_window(0)).abs().max() > 1e-3  # priming changes the prediction
    for t in range(1, 6):
        out = policy.act(x[t], xd[t], f[t])
    assert (out - first_window(5)).abs().max() > 1e-3  # later ticks carry their history, not a fresh priming
    policy.reset(torch.tensor([False, True, False]))
    out = policy.act(x[6], xd[6], f[6])
    torch.testing.assert_close(out[1], first_window(6)[1], rtol=1e-5, atol=1e-5)
    assert (out[0] - first_window(6)[0]).abs().max() > 1e-3
