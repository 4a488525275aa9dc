"""Which wrench a training row pairs with its state, against what the closed loop feeds the skill
(skill_model/features.py pair_rows, ModelConfig.wrench_pairing, docs/skill_model.md)."""

import numpy as np
import pytest
import torch

from skill_model.checkpoint import model_from_payload, model_payload
from skill_model.features import STATE_WIDTH, feature_columns, pair_rows, stack_demos
from skill_model.model import ModelConfig
from skill_model.policy import SkillPolicy
from skill_model.previous_tick import PreviousTickPolicy
from skill_model.sampler import SubsequenceSampler
from skill_model.shared_samples import carried_losses, pivot_losses
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model, held_out_loss


def test_pair_rows_moves_the_state_one_network_step_later_within_each_demo():
    demos = synthetic_demos(3, 0, 20, 30)
    rows, lengths = stack_demos(demos)
    assert pair_rows(rows, lengths, 4, "same_frame") is rows
    paired = pair_rows(rows, lengths, 4, "previous_step")
    np.testing.assert_array_equal(paired[:, STATE_WIDTH:], rows[:, STATE_WIDTH:])  # the wrenches stay put
    start = 0
    for n in lengths:
        for t in range(n):
            src = start + min(t + 4, n - 1)  # the last 4 rows repeat the demo's last state, never crossing into the next
            np.testing.assert_array_equal(paired[start + t, :STATE_WIDTH], rows[src, :STATE_WIDTH])
        start += n
    with pytest.raises(ValueError, match="wrench pairing"):
        pair_rows(rows, lengths, 4, "next")


@pytest.mark.parametrize("pairing", ["same_frame", "previous_step"])
def test_sampler_pairs_each_window_row_as_configured(pairing):
    stride, memory = 3, 2
    demos = synthetic_demos(4, 1, 40, 60)
    rows, _ = stack_demos(demos)
    sampler = SubsequenceSampler.from_demos(demos, lambda r: r, lambda r: r, memory, seed=0, stride=stride,
                                            wrench_pairing=pairing)
    pivots = sampler.pivots(200)
    inputs, labels = sampler.gather(pivots)
    np.testing.assert_array_equal(labels, rows[pivots + stride, STATE_WIDTH:].astype(np.float32))
    lag = stride if pairing == "previous_step" else 0
    for i, back in enumerate(range(memory, -1, -1)):
        row = pivots - back * stride
        np.testing.assert_array_equal(inputs[:, i, :STATE_WIDTH], rows[row + lag, :STATE_WIDTH].astype(np.float32))
        np.testing.assert_array_equal(inputs[:, i, STATE_WIDTH:], rows[row, STATE_WIDTH:].astype(np.float32))
    if pairing == "previous_step":  # the last input state is the one the label is chosen in
        np.testing.assert_array_equal(inputs[:, -1, :STATE_WIDTH], rows[pivots + stride, :STATE_WIDTH].astype(np.float32))


def _held_wrench_rollout(stride: int, frames: int, seed: int):
    """A trajectory as a closed loop at ``stride`` drives it: the wrench changes only every ``stride`` frames."""
    rng = np.random.default_rng(seed)
    blocks = rng.normal(0.0, 3.0, (frames // stride + 1, 6))
    f_h = np.repeat(blocks, stride, axis=0)[:frames]
    x = np.zeros((frames, 7))
    x[:, :3] = 0.03 + np.cumsum(1e-4 * f_h[:, :3], axis=0)
    angle = np.cumsum(1e-3 * f_h[:, 4])
    x[:, 3], x[:, 5] = np.cos(angle / 2), np.sin(angle / 2)
    x_dot = np.concatenate([1e-2 * f_h[:, :3], 1e-1 * f_h[:, 3:]], axis=1) + rng.normal(0, 1e-3, (frames, 6))
    return x, x_dot, f_h


def test_the_closed_loop_feeds_the_previous_step_pairing_not_the_same_frame_one():
    """Record the rows SkillPolicy hands its network at each tick; they are the ``previous_step`` training rows."""
    stride, frames = 5, 60
    model = build_model(ModelConfig(units=6, k=2, stride=stride), synthetic_demos(3, 0, 80, 100), seed=0).eval()
    seen = []
    standardise = model.standardise_inputs

    def spy(rows):
        seen.append(rows.clone())
        return standardise(rows)

    model.standardise_inputs = spy
    policy = SkillPolicy(model, num_worlds=1, mode="mean", hold=stride)
    x, x_dot, f_h = _held_wrench_rollout(stride, frames, seed=3)
    for k in range(frames):
        prev = f_h[k - 1] if k > 0 else np.zeros(6)  # the wrench applied during the frame before k
        policy.act(torch.tensor(x[k : k + 1], dtype=torch.float32), torch.tensor(x_dot[k : k + 1], dtype=torch.float32),
                   torch.tensor(prev[None], dtype=torch.float32))
    ticks = np.arange(0, frames, stride)
    fed = torch.cat(seen).numpy()
    assert fed.shape == (len(ticks), 19)
    rows = np.concatenate([x, x_dot, f_h], axis=1)
    lengths = np.array([frames])
    previous = pair_rows(rows, lengths, stride, "previous_step").astype(np.float32)
    same = rows.astype(np.float32)
    for j, tick in enumerate(ticks[1:], start=1):
        # the tick at frame k sees x_k and the wrench held since k - s: training row k - s under previous_step
        np.testing.assert_allclose(fed[j], previous[tick - stride], rtol=1e-6, atol=1e-7)
        assert not np.allclose(fed[j], same[tick - stride])  # same_frame: the state one step older
        assert not np.allclose(fed[j], same[tick])  # ... or the wrench one step newer
    np.testing.assert_array_equal(fed[0, STATE_WIDTH:], 0.0)  # the first tick: nothing applied yet


def test_the_pairing_is_a_model_option_kept_by_checkpoints():
    assert "wrench_pairing" not in ModelConfig().to_dict()  # older checkpoints compare and resume unchanged
    cfg = ModelConfig(units=5, k=2, wrench_pairing="previous_step")
    assert cfg.to_dict()["wrench_pairing"] == "previous_step"
    model = build_model(cfg, synthetic_demos(2, 0, 40, 50), seed=0)
    assert model_from_payload(model_payload(model)).config.wrench_pairing == "previous_step"
    with pytest.raises(ValueError, match="wrench_pairing"):
        ModelConfig(wrench_pairing="same_step")


def test_held_out_scores_pair_rows_as_the_model_was_trained():
    """pivot_losses and carried_losses score a previous_step model on previous_step rows: on the training curve's
    samples the per-pivot losses average to its held-out loss."""
    stride, memory = 2, 3
    train, valid = synthetic_demos(4, 0, 60, 90), synthetic_demos(3, 1, 40, 70)
    model = build_model(ModelConfig(units=8, k=3, stride=stride, wrench_pairing="previous_step"), train, seed=0).eval()
    standard_in, standard_out = model.standardisers()
    cols = feature_columns(model.config.features)
    sampler = SubsequenceSampler.from_demos(valid, lambda r: standard_in.apply(r)[:, cols], standard_out.apply,
                                            memory, seed=3, stride=stride, wrench_pairing="previous_step")
    pivots = sampler.pivots(257)
    inputs, labels = (torch.from_numpy(a) for a in sampler.gather(pivots))
    expected, _ = held_out_loss(model, inputs, labels, chunk=100)
    np.testing.assert_allclose(pivot_losses(model, memory, valid, pivots).mean(), expected, rtol=1e-5, atol=1e-6)
    same = build_model(ModelConfig(units=8, k=3, stride=stride), train, seed=0).eval()
    same.load_state_dict(model.state_dict())  # the same weights, scored on the other pairing's rows
    assert abs(pivot_losses(same, memory, valid, pivots).mean() - expected) > 1e-4
    carried = carried_losses(model, valid)
    assert np.isfinite(carried).sum() > 0
    assert not np.allclose(np.nan_to_num(carried), np.nan_to_num(carried_losses(same, valid)))


def test_previous_tick_policy_feeds_the_same_frame_training_rows():
    """Wrapped, the closed loop hands the network exactly the same_frame rows: the previous tick's state with the
    wrench chosen there (held since)."""
    stride, frames = 5, 60
    model = build_model(ModelConfig(units=6, k=2, stride=stride), synthetic_demos(3, 0, 80, 100), seed=0).eval()
    seen = []
    standardise = model.standardise_inputs
    model.standardise_inputs = lambda rows: (seen.append(rows.clone()), standardise(rows))[1]
    policy = PreviousTickPolicy(SkillPolicy(model, num_worlds=1, mode="mean", hold=stride))
    x, x_dot, f_h = _held_wrench_rollout(stride, frames, seed=4)
    for k in range(frames):
        prev = f_h[k - 1] if k > 0 else np.zeros(6)
        policy.act(torch.tensor(x[k : k + 1], dtype=torch.float32), torch.tensor(x_dot[k : k + 1], dtype=torch.float32),
                   torch.tensor(prev[None], dtype=torch.float32))
    fed = torch.cat(seen).numpy()
    rows = np.concatenate([x, x_dot, f_h], axis=1).astype(np.float32)
    ticks = np.arange(0, frames, stride)
    assert fed.shape == (len(ticks), 19)
    np.testing.assert_allclose(fed[0, :STATE_WIDTH], rows[0, :STATE_WIDTH], rtol=1e-6)  # first tick: its own state
    for j, tick in enumerate(ticks[1:], start=1):
        np.testing.assert_allclose(fed[j], rows[tick - stride], rtol=1e-6, atol=1e-7)


def test_previous_tick_policy_keeps_each_worlds_own_ticks_and_resets():
    class Recorder:
        num_worlds, hold, device = 3, 2, torch.device("cpu")
        status = torch.zeros(3, dtype=torch.int8)

        def __init__(self):
            self.calls, self.resets = [], []

        def reset(self, mask=None):
            self.resets.append(mask)

        def act(self, x, x_dot, f_h_prev):
            self.calls.append(x[:, 0].clone())
            return torch.zeros(3, 6)

    inner = Recorder()
    policy = PreviousTickPolicy(inner)
    policy.reset()
    frame = lambda k: torch.full((3, 7), float(k))  # the pose's first entry is the frame number
    for k in range(3):
        policy.act(frame(k), torch.zeros(3, 6), torch.zeros(3, 6))
    policy.reset(torch.tensor([False, True, False]))  # world 1 starts afresh at frame 3
    for k in range(3, 6):
        policy.act(frame(k), torch.zeros(3, 6), torch.zeros(3, 6))
    got = torch.stack(inner.calls).numpy()
    # worlds 0 and 2 tick at 0, 2, 4 and see 0, 0, 2; world 1 as they until its reset, then ticks at 3, 5 seeing 3, 3
    np.testing.assert_array_equal(got[:, 0], [0, 1, 0, 3, 2, 5])
    np.testing.assert_array_equal(got[:, 1], [0, 1, 0, 3, 4, 3])
    assert inner.resets[0] is None and inner.resets[1].tolist() == [False, True, False]
