"""Held-out loss of skills with different memories N on the same samples (section 5.1.4, Fig. 5.5).

A model of memory N predicts the wrench one network step after a pivot ``t`` from the rows
``t - N·s, …, t`` (``s`` = stride, :class:`skill_model.sampler.SubsequenceSampler`), so it can only be scored
where ``t ≥ N·s``. The held-out samples of its training curve are therefore drawn from a different part of
the data for every N: they leave out the first ``N·s`` steps of each demonstration and every demonstration
shorter than ``(N + 1)·s`` — at stride 10 and N = 100, the first 10 s of each demo. Their losses measure
the memory and the samples at once. Here every model is scored on the same pivots: the steps of every held-out
demonstration at which the longest memory compared can predict (:func:`pivot_losses`).

In closed loop the skill does not see windows: its encoder state runs on from the start of the rollout
(:class:`skill_model.policy.SkillPolicy`), so after ``t`` it has seen ``t / s`` steps — fewer than its training
windows while ``t < N·s``, more afterwards. :func:`carried_losses` scores a model that way on the held-out
demonstrations, with the state carried from each demonstration's first step.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from skill_model.features import WRENCH_DIM, DemoLike, demo_starts, feature_columns, pair_rows, stack_demos
from skill_model.mdn import mixture_log_prob, mixture_mean
from skill_model.model import SkillModel


def shared_pivots(lengths: np.ndarray, memory: int, stride: int, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Pivots every model of memory ``≤ memory`` at ``stride`` can be scored on.

    In each demonstration of ``lengths (D,)`` (steps) the pivots are ``t = memory·stride, memory·stride + step,
    …`` while ``t + stride < T`` (the label one network step later is recorded). Returns ``(rows (P,), demo (P,))``:
    rows into the demonstrations concatenated in order (:func:`skill_model.features.stack_demos`), and which
    demonstration each pivot lies in. A demonstration too short for one pivot contributes none.
    """
    if memory < 0 or stride < 1 or step < 1:
        raise ValueError(f"need memory N >= 0, stride >= 1 and step >= 1; got {memory}, {stride}, {step}")
    lengths = np.asarray(lengths, dtype=np.int64)
    starts = demo_starts(lengths)
    per_demo = [np.arange(memory * stride, length - stride, step, dtype=np.int64) for length in lengths]
    rows = np.concatenate([start + t for start, t in zip(starts, per_demo)])
    demo = np.repeat(np.arange(len(lengths)), [len(t) for t in per_demo])
    return rows, demo


@torch.no_grad()
def pivot_losses(model: SkillModel, memory: int, demos: Sequence[DemoLike], pivots: np.ndarray,
                 chunk: int = 2048) -> np.ndarray:
    """The held-out loss of ``model`` (memory ``memory``) at each of ``pivots (P,)``, ``(P,)``.

    ``pivots`` are rows into ``demos`` concatenated (:func:`shared_pivots`), each with ``memory·stride`` rows of
    history in its own demonstration. The loss is the training curve's (:func:`skill_model.training.held_out_loss`,
    whose mean over the same samples it equals): the NLL of the standardised wrench one network step later
    (eq. 3.19) for an MDN head, the squared error summed over the 6 wrench dimensions for the deterministic one.
    """
    stride = model.config.stride
    rows, lengths = stack_demos(demos)
    first = demo_starts(lengths)
    pivots = np.asarray(pivots, dtype=np.int64)
    demo_of = np.searchsorted(first, pivots, side="right") - 1
    if pivots.size and (pivots.min() < 0 or pivots.max() >= rows.shape[0]
                        or (pivots - first[demo_of] < memory * stride).any()
                        or (pivots + stride >= first[demo_of] + lengths[demo_of]).any()):
        raise ValueError(f"every pivot needs {memory}·{stride} rows of history and a label {stride} rows later "
                         "inside its own demonstration (skill_model.shared_samples.shared_pivots)")
    inputs, labels = _standardised(model, rows, lengths)
    offsets = np.arange(-memory, 1, dtype=np.int64) * stride
    device = model.in_mean.device
    was_training = model.training
    model.eval()
    out = np.empty(pivots.shape[0])
    for i in range(0, pivots.shape[0], chunk):
        p = pivots[i : i + chunk]
        seq = torch.from_numpy(inputs[p[:, None] + offsets]).to(device)
        params, _ = model(seq)
        out[i : i + chunk] = _loss(model, params, torch.from_numpy(labels[p + stride]).to(device))
    model.train(was_training)
    return out


@torch.no_grad()
def carried_losses(model: SkillModel, demos: Sequence[DemoLike], chunk: int = 256) -> np.ndarray:
    """The held-out loss at every step ``t`` of ``demos`` with the encoder state carried from the demo's start,
    as in closed loop: ``(ΣT,)``, rows of the demos concatenated, NaN where no label follows (``t + s ≥ T``).

    The state at ``t`` is the one after the steps ``t mod s, t mod s + s, …, t`` from a zero state — the skill's
    ticks, had it started at the demo's first step with that phase. The loss is :func:`pivot_losses`' kind.
    """
    stride = model.config.stride
    rows, lengths = stack_demos(demos)
    inputs, labels = _standardised(model, rows, lengths)
    first = demo_starts(lengths)
    # one sequence per demo and phase: its rows, and each row's label one network step later (-1: none)
    sequences = [np.arange(f + phase, f + n, stride) for f, n in zip(first, lengths) for phase in range(min(stride, n))]
    device = model.in_mean.device
    was_training = model.training
    model.eval()
    out = np.full(rows.shape[0], np.nan)
    for i in range(0, len(sequences), chunk):
        group = sequences[i : i + chunk]
        width = max(len(g) for g in group)
        index = np.stack([np.pad(g, (0, width - len(g)), constant_values=-1) for g in group])  # (G, L), -1 padded
        label_row = np.full_like(index, -1)
        label_row[:, :-1] = index[:, 1:]  # the next tick's row holds the label (-1 past a sequence's end)
        seq = torch.from_numpy(inputs[np.maximum(index, 0)]).to(device)
        y = torch.from_numpy(labels[np.maximum(label_row, 0)]).to(device)
        state = None
        for step in range(width - 1):
            params, state = model(seq[:, step : step + 1], state)
            has = label_row[:, step] >= 0
            out[index[has, step]] = _loss(model, params, y[:, step])[has]
    model.train(was_training)
    return out


def _standardised(model: SkillModel, rows: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The model's standardised inputs ``(ΣT, F)`` and labels ``(ΣT, 6)`` of demos ``rows (ΣT, 19)``, ``lengths (D,)``,
    float32, computed as in training (numpy, float64 first; rows paired as the model was trained,
    :func:`skill_model.features.pair_rows`)."""
    standard_in, standard_out = model.standardisers()
    paired = pair_rows(rows, lengths, model.config.stride, model.config.wrench_pairing)
    inputs = standard_in.apply(paired)[:, feature_columns(model.config.features)].astype(np.float32)
    return inputs, standard_out.apply(rows[:, -WRENCH_DIM:]).astype(np.float32)


def _loss(model: SkillModel, params, y: torch.Tensor) -> np.ndarray:
    """Per-sample loss ``(B,)``: the NLL (eq. 3.19) for an MDN head, the summed squared error for the MSE head."""
    loss = -mixture_log_prob(params, y) if model.config.head == "mdn" else (mixture_mean(params) - y).square().sum(-1)
    return loss.double().cpu().numpy()


def demo_means(values: np.ndarray, demo: np.ndarray, n_demos: int) -> np.ndarray:
    """Mean of ``values (P,)`` per demonstration ``demo (P,)``, ``(n_demos,)``; NaN for a demo without pivots."""
    sums = np.bincount(demo, weights=values, minlength=n_demos)
    counts = np.bincount(demo, minlength=n_demos)
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
