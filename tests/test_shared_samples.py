"""Fig. 5.5's held-out loss on pivots shared by every memory N (skill_model/shared_samples.py)."""

import numpy as np
import pytest
import torch

from skill_model.features import feature_columns
from skill_model.model import ModelConfig
from skill_model.sampler import SubsequenceSampler
from skill_model.shared_samples import carried_losses, demo_means, pivot_losses, shared_pivots
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model, held_out_loss


def test_shared_pivots_are_every_step_the_longest_memory_can_predict():
    lengths = np.array([30, 8, 50])
    rows, demo = shared_pivots(lengths, memory=2, stride=3, step=3)
    first = np.array([0, 30, 38])
    t = rows - first[demo]
    np.testing.assert_array_equal(demo, [0] * 7 + [2] * 14)  # demo 1 is too short for any pivot
    np.testing.assert_array_equal(t[demo == 0], np.arange(6, 27, 3))  # history t - 6 >= 0, label t + 3 < 30
    np.testing.assert_array_equal(t[demo == 2], np.arange(6, 47, 3))
    # every shorter memory can be scored there too: its window lies inside the same demo
    assert (t - 2 * 3 >= 0).all() and (t + 3 < lengths[demo]).all()
    np.testing.assert_array_equal(shared_pivots(lengths, 2, 3, 1)[0][:3], [6, 7, 8])
    with pytest.raises(ValueError, match="step"):
        shared_pivots(lengths, 2, 3, 0)


@pytest.mark.parametrize("head, memory, stride", [("mdn", 3, 2), ("mse", 0, 1), ("mdn", 5, 1)])
def test_pivot_losses_average_to_the_training_curves_held_out_loss(head, memory, stride):
    """On the samples the training curve scores, the per-pivot losses average to its value: the two are one measure."""
    train, valid = synthetic_demos(4, 0, 60, 90), synthetic_demos(3, 1, 40, 70)
    model = build_model(ModelConfig(units=8, k=3, head=head, stride=stride), train, seed=0).eval()
    standard_in, standard_out = model.standardisers()
    cols = feature_columns(model.config.features)
    sampler = SubsequenceSampler.from_demos(valid, lambda r: standard_in.apply(r)[:, cols], standard_out.apply,
                                            memory, seed=3, stride=stride)
    pivots = sampler.pivots(257)
    inputs, labels = (torch.from_numpy(a) for a in sampler.gather(pivots))
    expected, _ = held_out_loss(model, inputs, labels, chunk=100)
    got = pivot_losses(model, memory, valid, pivots, chunk=64)
    assert got.shape == (257,) and np.isfinite(got).all()
    np.testing.assert_allclose(got.mean(), expected, rtol=1e-5, atol=1e-6)


def test_pivot_losses_refuse_a_pivot_without_its_history():
    valid = synthetic_demos(2, 1, 40, 50)
    model = build_model(ModelConfig(units=8, k=2, stride=2), valid, seed=0)
    with pytest.raises(ValueError, match="history"):
        pivot_losses(model, 4, valid, np.array([7]))  # needs 4·2 rows before it in demo 0
    length0 = len(valid[0].x)
    with pytest.raises(ValueError, match="history"):
        pivot_losses(model, 0, valid, np.array([length0 - 1]))  # its label would lie in demo 1


def test_demo_means_weight_each_demo_alike():
    values, demo = np.array([1.0, 1.0, 1.0, 4.0]), np.array([0, 0, 0, 2])
    np.testing.assert_array_equal(demo_means(values, demo, 3), [1.0, np.nan, 4.0])  # demo 1 has no pivots


@pytest.mark.parametrize("cell, stride", [("lstm", 3), ("gru", 1), ("mlp", 2)])
def test_carried_state_is_the_window_back_to_the_demos_start(cell, stride):
    """With the state carried from a demo's start, the loss at t is the loss of the window reaching back to the
    first step of t's phase: memory (t - t mod s) / s."""
    demos = synthetic_demos(3, 2, 20, 35)
    model = build_model(ModelConfig(cell=cell, units=8, k=2, stride=stride), demos, seed=1).eval()
    carried = carried_losses(model, demos, chunk=4)
    lengths = np.array([len(d.x) for d in demos])
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    for d, (f, n) in enumerate(zip(first, lengths)):
        t = np.arange(n)
        assert np.isnan(carried[f + t[t + stride >= n]]).all()  # no label after the end
        for step in t[t + stride < n]:
            memory = 0 if cell == "mlp" else (step - step % stride) // stride
            window = pivot_losses(model, memory, demos, np.array([f + step]))[0]
            np.testing.assert_allclose(carried[f + step], window, rtol=1e-4, atol=1e-5)
