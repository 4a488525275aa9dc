"""The skill run on its training windows (skill_model/window_policy.py) instead of a carried state."""

import pytest
import torch

from skill_model.mdn import mixture_mean
from skill_model.model import ModelConfig
from skill_model.policy import SkillPolicy
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model
from skill_model.window_policy import WindowedSkillPolicy


@pytest.fixture(scope="module")
def demos():
    return synthetic_demos(3, seed=0, min_steps=60, max_steps=80)


def _inputs(b, t, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(t, b, 7, generator=g) * 0.01
    x[..., 3] += 1.0
    x[..., 3:] = x[..., 3:] / x[..., 3:].norm(dim=-1, keepdim=True)
    return x, torch.randn(t, b, 6, generator=g) * 0.01, torch.randn(t, b, 6, generator=g)


def _lstm_and_inputs(demos, b, t, window):
    """A small LSTM-MDN, inputs for ``b`` worlds over ``t`` frames, their rows ``(b, t, 19)`` and a windowed policy."""
    model = build_model(ModelConfig(units=7, k=3), demos, seed=1).eval()
    x, xd, f = _inputs(b, t)
    return model, (x, xd, f), torch.cat([x, xd, f], -1).transpose(0, 1), WindowedSkillPolicy(model, b, window, mode="mean")


def _window_forward(model, rows):
    """The least-squares wrench of the model on ``rows (B, L, 19)`` from a zero state, as in training."""
    with torch.no_grad():
        params, _ = model(model.standardise_inputs(rows))
    return model.wrench_from_standard(mixture_mean(params))


@pytest.mark.parametrize("cell, hold", [("lstm", 1), ("gru", 2), ("mlp", 1)])
def test_each_prediction_is_the_training_forward_on_the_last_window(demos, cell, hold):
    model = build_model(ModelConfig(cell=cell, units=7, k=3), demos, seed=1).eval()
    window, frames = 3, 12
    x, xd, f = _inputs(2, frames)
    rows = torch.cat([x, xd, f], -1).transpose(0, 1)  # (B, T, 19)
    policy = WindowedSkillPolicy(model, 2, window, mode="mean", hold=hold)
    for t in range(frames):
        out = policy.act(x[t], xd[t], f[t])
        ticks = list(range(0, t + 1, hold))[-window:]  # the rows taken at the last `window` predictions
        torch.testing.assert_close(out, _window_forward(model, rows[:, ticks]), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("start_padding", [0, 3])
def test_a_window_longer_than_the_rollout_is_the_carried_state(demos, start_padding):
    """Also for a model trained with rest rows before each demo: both prime a fresh world with them."""
    model = build_model(ModelConfig(units=7, k=3, start_padding=start_padding), demos, seed=1).eval()
    x, xd, f = _inputs(3, 8)
    carried, windowed = SkillPolicy(model, 3, mode="mean"), WindowedSkillPolicy(model, 3, 50, mode="mean")
    for t in range(8):
        torch.testing.assert_close(windowed.act(x[t], xd[t], f[t]), carried.act(x[t], xd[t], f[t]), rtol=1e-5, atol=1e-5)


def test_reset_empties_only_the_masked_worlds_windows(demos):
    model, (x, xd, f), rows, policy = _lstm_and_inputs(demos, 2, 7, window=4)
    for t in range(7):
        if t == 4:
            policy.reset(torch.tensor([False, True]))
        out = policy.act(x[t], xd[t], f[t])
    torch.testing.assert_close(out[0], _window_forward(model, rows[:1, 3:7])[0], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(out[1], _window_forward(model, rows[1:, 4:7])[0], rtol=1e-5, atol=1e-5)


def test_a_bad_world_leaves_its_window_and_the_others_alone(demos):
    model, (x, xd, f), rows, policy = _lstm_and_inputs(demos, 2, 5, window=3)
    for t in range(5):
        xt = x[t].clone()
        if t == 2:
            xt[1, 0] = float("nan")
        out = policy.act(xt, xd[t], f[t])
        if t == 2:
            assert policy.status.tolist() == [0, 1] and out[1].abs().sum() == 0
    torch.testing.assert_close(out[0], _window_forward(model, rows[:1, 2:5])[0], rtol=1e-5, atol=1e-5)
    # world 1 missed its row of t = 2: its window holds t = 1, 3, 4
    torch.testing.assert_close(out[1], _window_forward(model, rows[1:, [1, 3, 4]])[0], rtol=1e-5, atol=1e-5)


def test_a_padded_models_first_windows_start_with_rest_rows(demos):
    """start_padding P = 2, window 4: the first prediction sees 2 rest rows at the pose and the row itself, the
    third sees 1 rest row and three rows, from then on rows only — the training's windows at a demo's start."""
    model = build_model(ModelConfig(units=7, k=3, start_padding=2), demos, seed=1).eval()
    x, xd, f = _inputs(1, 5)
    rows = torch.cat([x, xd, f], -1).transpose(0, 1)  # (1, 5, 19)
    rest = torch.zeros(1, 2, 19)
    rest[..., :7] = rows[:, :1, :7]
    policy = WindowedSkillPolicy(model, 1, 4, mode="mean")
    expected = [torch.cat([rest, rows[:, :1]], 1), torch.cat([rest, rows[:, :2]], 1),
                torch.cat([rest[:, :1], rows[:, :3]], 1), rows[:, :4], rows[:, 1:5]]
    for t in range(5):
        torch.testing.assert_close(policy.act(x[t], xd[t], f[t]), _window_forward(model, expected[t]), rtol=1e-5,
                                   atol=1e-5)


def test_windowed_inference_refuses_an_empty_window(demos):
    with pytest.raises(ValueError, match="at least 1"):
        WindowedSkillPolicy(build_model(ModelConfig(units=7, k=3), demos, seed=1), 2, 0)
