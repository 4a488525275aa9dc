"""Architecture, parameter counts, standardisation and input validation of the skill model."""

import numpy as np
import pytest
import torch

from skill_model.features import feature_columns, parse_features, stack_demos
from skill_model.model import ModelConfig, SkillModel
from skill_model.params import budget_for_k, count_parameters, units_for_budget
from skill_model.standardise import Standardiser
from skill_model.synthetic import SyntheticDemo, synthetic_demos
from skill_model.training import build_model


@pytest.fixture(scope="module")
def demos():
    return synthetic_demos(4, seed=0, min_steps=60, max_steps=80)


@pytest.mark.parametrize("cell", ["lstm", "gru", "mlp"])
@pytest.mark.parametrize("head", ["mdn", "mse"])
@pytest.mark.parametrize("features", ["x", "x_dot", "x,x_dot", "x,x_dot,f_h"])
def test_parameter_count_matches_the_built_model(demos, cell, head, features):
    cfg = ModelConfig(cell=cell, head=head, units=13, k=3, features=features)
    model = build_model(cfg, demos, seed=0)
    n = sum(p.numel() for p in model.parameters() if p.requires_grad)
    assert n == count_parameters(cell, head, cfg.n_inputs, 13, 3)


def test_lstm_mdn_count_by_hand():
    # eq. (3.10): 4 gates · m(c_in + m) weights + torch's two bias vectors; eq. (3.15): (2m + 1) · k(c + 2)
    m, k = 10, 2
    assert count_parameters("lstm", "mdn", 19, m, k) == 4 * m * (19 + m) + 8 * m + (2 * m + 1) * k * 8


@pytest.mark.parametrize("k", [1, 2, 4, 8, 16, 32])
def test_units_for_budget_is_closest_to_the_budget(k):
    budget = budget_for_k(k, exceptions={})
    m = units_for_budget(budget, "lstm", "mdn", k, 19)
    err = abs(count_parameters("lstm", "mdn", 19, m, k) - budget)
    assert err <= abs(count_parameters("lstm", "mdn", 19, m + 1, k) - budget)
    assert err <= abs(count_parameters("lstm", "mdn", 19, m - 1, k) - budget)
    assert err / budget < 0.03
    # more kernels need a wider head, so fewer LSTM units for the same budget
    if k > 1:
        assert m < units_for_budget(budget, "lstm", "mdn", k // 2, 19)


def test_thesis_budget_exceptions_are_configurable():
    assert budget_for_k(1) == 50_000 and budget_for_k(2) == 30_000 and budget_for_k(4) == 15_000
    assert budget_for_k(1, exceptions={}) == 15_000
    assert budget_for_k(8, default=20_000, exceptions={8: 1}) == 1


def test_standardisation_round_trip_and_moments(demos):
    rows, _ = stack_demos(demos)
    s = Standardiser.fit(rows)
    z = s.apply(rows)
    np.testing.assert_allclose(s.invert(z), rows, atol=1e-12)
    varying = rows.std(0) > 1e-8
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-6)
    np.testing.assert_allclose(z.std(0)[varying], 1, rtol=1e-6)
    # qx and qz never move in the synthetic demos: centred, not blown up
    assert (~varying).any() and np.all(np.abs(z[:, ~varying]) < 1e-6)


def test_model_units_conversion_round_trip(demos):
    model = build_model(ModelConfig(units=8, k=2, features="x,f_h"), demos, seed=0)
    f_h = torch.randn(5, 6) * 3
    torch.testing.assert_close(model.wrench_from_standard(model.standardise_wrench(f_h)), f_h, rtol=1e-5, atol=1e-5)
    rows = torch.as_tensor(stack_demos(demos)[0][:50], dtype=torch.float32)
    z = model.standardise_inputs(rows)
    assert z.shape == (50, 13)
    inputs, _ = model.standardisers()
    expected = inputs.apply(rows.double().numpy())[:, feature_columns(("x", "f_h"))]
    np.testing.assert_allclose(z.numpy(), expected, rtol=1e-4, atol=1e-4)


def test_lstm_encoding_is_last_hidden_and_cell_state(demos):
    model = build_model(ModelConfig(units=6, k=2, dropout=0.0), demos, seed=0)
    seq = torch.randn(3, 5, 19)
    enc, (h, c) = model.encode(seq)
    out, (h2, c2) = model.encoder(seq)
    torch.testing.assert_close(enc, torch.cat([out[:, -1], c2[0]], -1))
    torch.testing.assert_close(enc[:, :6], h[0])


def test_wrong_feature_count_raises_clear_error(demos):
    model = build_model(ModelConfig(units=6, k=2, features="x,x_dot"), demos, seed=0)
    with pytest.raises(ValueError, match=r"\(B, L, 13\).*x,x_dot.*\(2, 4, 19\)"):
        model(torch.zeros(2, 4, 19))
    with pytest.raises(ValueError, match="width 19"):
        model.standardise_inputs(torch.zeros(2, 13))


def test_bad_demos_raise_clear_errors(demos):
    good = demos[0]
    wrong_x = SyntheticDemo(x=good.x[:, :6], x_dot=good.x_dot, f_h=good.f_h, t=good.t)
    with pytest.raises(ValueError, match=r"demo 1: x must have shape \(T, 7\); got \(\d+, 6\)"):
        stack_demos([good, wrong_x])
    nan_f = good.f_h.copy()
    nan_f[7, 2] = np.nan
    with pytest.raises(ValueError, match=r"demo 0: f_h contains 1 non-finite values \(first at step 7, column 2\)"):
        stack_demos([SyntheticDemo(x=good.x, x_dot=good.x_dot, f_h=nan_f, t=good.t)])
    short = SyntheticDemo(x=good.x, x_dot=good.x_dot[:-1], f_h=good.f_h, t=good.t)
    with pytest.raises(ValueError, match="x_dot has"):
        stack_demos([short])
    with pytest.raises(ValueError, match="empty"):
        stack_demos([])


def test_bad_configs_raise():
    with pytest.raises(ValueError, match="features"):
        parse_features("x,force")
    with pytest.raises(ValueError, match="cell"):
        ModelConfig(cell="transformer")
    with pytest.raises(ValueError, match="dropout"):
        ModelConfig(dropout=1.0)
    with pytest.raises(ValueError, match="standardisers"):
        SkillModel(ModelConfig(), Standardiser(np.zeros(13), np.ones(13)), Standardiser(np.zeros(6), np.ones(6)))
