"""Sampler, training loop, learning curves and exact resumption (sections 3.3.3–3.3.4)."""

import numpy as np
import pytest
import torch

from skill_model.curves import plateau_index, read_curve_csv, time_to_plateau
from skill_model.mdn import mixture_mean
from skill_model.model import ModelConfig
from skill_model.sampler import SubsequenceSampler, pad_starts
from skill_model.synthetic import SyntheticDemo, synthetic_demos
from skill_model.training import TrainConfig, train

CURVE_KEYS = ("iteration", "train_loss", "eval_loss", "eval_mse")


def _tagged_arrays(lengths):
    """Rows whose first two columns name (demo, step), so every gathered element can be traced back."""
    demo = np.repeat(np.arange(len(lengths)), lengths)
    step = np.concatenate([np.arange(n) for n in lengths])
    rows = np.stack([demo, step, np.zeros_like(demo)], 1).astype(np.float64)
    labels = np.zeros((len(demo), 6))
    labels[:, 0], labels[:, 1] = demo, step
    return rows, labels


@pytest.mark.parametrize("memory,stride", [(0, 1), (3, 1), (4, 3)])
def test_sampler_draws_contiguous_subsequences_inside_one_demo(memory, stride):
    lengths = np.array([40, 1, 25, 60])  # demo 1 has no successor for any pivot
    rows, labels = _tagged_arrays(lengths)
    s = SubsequenceSampler(rows, labels, lengths, memory=memory, seed=0, stride=stride)
    inputs, y = s.sample(20_000)
    assert inputs.shape == (20_000, memory + 1, 3) and y.shape == (20_000, 6)
    demo, step = inputs[..., 0], inputs[..., 1]
    assert (demo == demo[:, :1]).all() and (y[:, 0] == demo[:, 0]).all()
    np.testing.assert_array_equal(np.diff(step, axis=1), stride)
    np.testing.assert_array_equal(y[:, 1], step[:, -1] + stride)  # label = f_h at t + s (eq. 3.9)
    assert (step[:, 0] >= 0).all() and (y[:, 1] < lengths[demo[:, 0].astype(int)]).all()
    assert 1 not in demo
    # every valid pivot of every usable demo is reachable, and demos are drawn uniformly (Fig. 3.16)
    for d in (0, 2, 3):
        sel = demo[:, -1] == d
        assert set(step[sel, -1].astype(int)) == set(range(memory * stride, lengths[d] - stride))
        assert abs(sel.mean() - 1 / 3) < 0.02


@pytest.mark.parametrize("memory,stride,pad", [(3, 2, 3), (4, 3, 2)])
def test_start_padding_makes_the_first_steps_labels(memory, stride, pad):
    lengths = np.array([30, 45])
    demo = np.repeat(np.arange(2), lengths)
    step = np.concatenate([np.arange(n) for n in lengths])
    rows = np.zeros((len(demo), 19))
    rows[:, 0], rows[:, 1], rows[:, 2] = demo, step, 7.0  # x: (demo, step, 7), then x_dot and f_h = step + 1
    rows[:, 7:] = step[:, None] + 1.0
    padded, plen = pad_starts(rows, lengths, pad * stride)
    np.testing.assert_array_equal(plen, lengths + pad * stride)
    s = SubsequenceSampler(padded, padded[:, -6:], plen, memory=memory, seed=0, stride=stride)
    inputs, y = s.sample(20_000)
    rest = inputs[..., 7] == 0  # a rest row: the demo's first pose, zero twist and wrench
    assert rest.any() and (inputs[..., 7:][rest] == 0).all() and (inputs[..., 1][rest] == 0).all()
    assert (y[:, 0] >= 1).all()  # every label is a recorded wrench, never a rest row's
    real_step = inputs[..., 7] - 1
    np.testing.assert_array_equal(np.diff(real_step[~rest.any(1)], axis=1), stride)
    pivot = real_step[:, -1]
    np.testing.assert_array_equal(y[:, 0] - 1, pivot + stride)
    for d, n in enumerate(lengths):  # pivots from (N - P) s on: the first seconds are labels now
        assert set(pivot[inputs[:, -1, 0] == d].astype(int)) == set(range((memory - pad) * stride, n - stride))
    # the rest rows sit before the real ones, and only before
    first_real = np.argmax(~rest, axis=1)
    assert (rest == (np.arange(memory + 1)[None] < first_real[:, None])).all()


def test_sampler_resumes_its_random_stream():
    lengths = np.array([30, 30])
    rows, labels = _tagged_arrays(lengths)
    a = SubsequenceSampler(rows, labels, lengths, memory=2, seed=5)
    a.sample(7)
    state = a.rng_state
    expected = a.sample(11)
    b = SubsequenceSampler(rows, labels, lengths, memory=2, seed=99)
    b.rng_state = state
    np.testing.assert_array_equal(b.sample(11)[0], expected[0])


def test_sampler_rejects_data_without_a_full_sample():
    rows, labels = _tagged_arrays(np.array([5, 6]))
    with pytest.raises(ValueError, match="no demonstration is long enough for N = 5"):
        SubsequenceSampler(rows, labels, np.array([5, 6]), memory=5, seed=0)


STRATEGY = np.array([2.0, -1.0, 1.5, 0.2, -0.1, 0.3])  # [N, N m]; the two strategies are ±STRATEGY


def _bimodal_demos(n, seed, steps=200):
    """The next wrench is ±v with a fair coin, independent of everything observed: the conditional
    mean is 0, the conditional density has two modes at ±v (section 3.3.2's washed-out average)."""
    rng = np.random.default_rng(seed)
    demos = []
    for _ in range(n):
        coin = rng.choice([-1.0, 1.0], size=(steps, 1))
        f_h = coin * STRATEGY + 0.05 * rng.standard_normal((steps, 6))
        # a constant state: the only input is the wrench history, which carries no information either
        demos.append(SyntheticDemo(x=np.tile([0.0, 0, 0.01, 1, 0, 0, 0], (steps, 1)), x_dot=np.zeros((steps, 6)),
                                   f_h=f_h, t=np.arange(steps) * 0.01))
    return demos


@pytest.mark.long
def test_mse_averages_the_modes_and_the_mdn_recovers_both(tmp_path):
    torch.set_num_threads(2)
    tr, va = _bimodal_demos(20, 0), _bimodal_demos(4, 1)
    tc = TrainConfig(memory=2, iterations=400, lr=5e-3, eval_interval=100, checkpoint_interval=400, eval_samples=512)
    mdn = train(ModelConfig(units=16, k=2, dropout=0.0), tr, va, tc, tmp_path / "mdn", progress=False)
    mse = train(ModelConfig(units=16, head="mse", dropout=0.0), tr, va, tc, tmp_path / "mse", progress=False)
    assert mdn.curve[-1]["eval_loss"] < mdn.curve[0]["eval_loss"] - 1.0

    rows = np.concatenate([np.concatenate([d.x, d.x_dot, d.f_h], 1) for d in va])[:64]
    seq = torch.as_tensor(rows, dtype=torch.float32).reshape(16, 4, 19)[:, :3]
    with torch.no_grad():
        p_mse, _ = mse.model(mse.model.standardise_inputs(seq))
        p_mdn, _ = mdn.model(mdn.model.standardise_inputs(seq))
    strategy = torch.as_tensor(STRATEGY, dtype=torch.float32)
    f_mse = mse.model.wrench_from_standard(mixture_mean(p_mse))
    assert f_mse.abs().max() < 0.25 * strategy.abs().max()  # the average of ±STRATEGY: neither strategy
    mu = mdn.model.wrench_from_standard(p_mdn.mu)  # (16, 2, 6) kernel centres [N, N m]
    order = mu[..., 0].argsort(-1)  # kernel with negative f_x first
    mu = torch.take_along_dim(mu, order[..., None], dim=1)
    torch.testing.assert_close(mu[:, 0], -strategy.expand(16, 6), atol=0.2, rtol=0)
    torch.testing.assert_close(mu[:, 1], strategy.expand(16, 6), atol=0.2, rtol=0)
    torch.testing.assert_close(p_mdn.alpha, torch.full_like(p_mdn.alpha, 0.5), atol=0.15, rtol=0)
    # the MDN's own least-squares estimate washes out exactly like the MSE model
    assert mdn.model.wrench_from_standard(mixture_mean(p_mdn)).abs().max() < 0.25 * strategy.abs().max()


class _Killed(Exception):
    pass


@pytest.mark.parametrize("wrench_input_noise", [0.0, 0.5])
def test_killed_run_resumes_to_the_same_curve(tmp_path, wrench_input_noise):
    torch.set_num_threads(1)
    tr, va = synthetic_demos(6, 0, 80, 120), synthetic_demos(2, 1, 80, 120)
    mc = ModelConfig(units=8, k=3, dropout=0.3)
    tc = TrainConfig(memory=5, iterations=60, batch_size=16, eval_interval=10, checkpoint_interval=20, eval_samples=64,
                     wrench_input_noise=wrench_input_noise)
    full = train(mc, tr, va, tc, tmp_path / "full", progress=False)

    def kill(row):
        if row["iteration"] == 50:  # the last checkpoint was at 40: iterations 41–50 are lost
            raise _Killed

    with pytest.raises(_Killed):
        train(mc, tr, va, tc, tmp_path / "run", callback=kill, progress=False)
    assert read_curve_csv(tmp_path / "run" / "curve.csv")[-1]["iteration"] == 40
    resumed = train(mc, tr, va, tc, tmp_path / "run", progress=False)
    np.testing.assert_array_equal(  # bitwise equal (NaN = the untrained row's missing train loss)
        [[r[k] for k in CURVE_KEYS] for r in resumed.curve], [[r[k] for k in CURVE_KEYS] for r in full.curve]
    )
    for a, b in zip(full.model.state_dict().values(), resumed.model.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    on_disk = read_curve_csv(resumed.curve_csv)
    np.testing.assert_allclose([r["eval_loss"] for r in on_disk], [r["eval_loss"] for r in full.curve], rtol=1e-6)
    assert resumed.curve_png.stat().st_size > 0
    # a checkpoint from another configuration is refused rather than silently mixed in
    with pytest.raises(ValueError, match="different configuration"):
        train(ModelConfig(units=9, k=3), tr, va, tc, tmp_path / "run", progress=False)


@pytest.mark.long
def test_wrench_input_noise_breaks_the_persistence_shortcut(tmp_path):
    """In the synthetic demos the next wrench equals the current one within a segment, so a model fed
    ``f_h`` leans on it; trained with noise on that input, its prediction depends far less on ``f_h``
    (measured: the change of the predicted mean per standardised unit of fed-back wrench)."""
    torch.set_num_threads(2)
    tr, va = synthetic_demos(16, 0, 150, 200, noise=0.05), synthetic_demos(4, 1, 150, 200, noise=0.05)
    mc = ModelConfig(units=16, k=3, dropout=0.0)
    sensitivity = {}
    for noise in (0.0, 2.0):
        tc = TrainConfig(memory=4, iterations=500, lr=5e-3, eval_interval=100, checkpoint_interval=500,
                         eval_samples=256, wrench_input_noise=noise)
        model = train(mc, tr, va, tc, tmp_path / f"n{noise}", progress=False).model
        rows = np.concatenate([np.concatenate([d.x, d.x_dot, d.f_h], 1) for d in va])[:400]
        seq = model.standardise_inputs(torch.as_tensor(rows, dtype=torch.float32).reshape(80, 5, 19))
        shifted = seq.clone()
        shifted[..., 13:] += 0.5
        with torch.no_grad():
            base = mixture_mean(model(seq)[0])
            moved = mixture_mean(model(shifted)[0])
        sensitivity[noise] = float((moved - base).norm(dim=-1).mean() / 0.5)
    assert sensitivity[2.0] < 0.5 * sensitivity[0.0], sensitivity


def test_patience_stops_at_the_plateau(tmp_path):
    tr, va = synthetic_demos(3, 0, 60, 80), synthetic_demos(1, 1, 60, 80)
    tc = TrainConfig(memory=3, iterations=1000, batch_size=8, eval_interval=5, checkpoint_interval=5, eval_samples=16,
                     patience=2, min_delta=100.0)
    r = train(ModelConfig(units=4, k=2), tr, va, tc, tmp_path, progress=False)
    assert r.stopped_early and r.curve[-1]["iteration"] == 10


def test_train_rejects_bad_inputs(tmp_path):
    tr = synthetic_demos(2, 0, 60, 80)
    with pytest.raises(ValueError, match="memory N = 0"):
        train(ModelConfig(cell="mlp"), tr, tr, TrainConfig(memory=3), tmp_path, progress=False)
    bad = SyntheticDemo(x=tr[0].x, x_dot=tr[0].x_dot.copy(), f_h=tr[0].f_h, t=tr[0].t)
    bad.x_dot[3, 0] = np.inf
    with pytest.raises(ValueError, match="demo 1: x_dot contains 1 non-finite"):
        train(ModelConfig(), [tr[1], bad], tr, TrainConfig(memory=3), tmp_path, progress=False)
    with pytest.raises(ValueError, match="multiple of eval_interval"):
        TrainConfig(eval_interval=300, checkpoint_interval=1000)
    with pytest.raises(ValueError, match="wrench_input_noise must be finite"):
        TrainConfig(wrench_input_noise=-0.1)
    with pytest.raises(ValueError, match=r"start_padding must lie in \[0, memory N = 3\]"):
        train(ModelConfig(start_padding=4), tr, tr, TrainConfig(memory=3), tmp_path, progress=False)
    with pytest.raises(ValueError, match="start_padding must be >= 0"):
        ModelConfig(start_padding=-1)
    with pytest.raises(ValueError, match="needs f_h among the model's features"):
        train(ModelConfig(features="x,x_dot"), tr, tr, TrainConfig(memory=3, wrench_input_noise=0.5), tmp_path, progress=False)


def test_plateau_index():
    assert plateau_index([10.0, 5.0, 2.0, 1.1, 1.0, 1.05]) == 3  # 95 % of the 9.0 gain: <= 1.45
    assert plateau_index([3.0, 3.0]) == 0
    rows = [{"iteration": i * 10, "eval_loss": v, "wall_s": i * 0.5} for i, v in enumerate([4.0, 2.0, 1.0, 1.0])]
    assert time_to_plateau(rows) == (1.0, 20)
