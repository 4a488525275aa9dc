"""Held-out loss of skills with different memories N on the same samples (section 5.1.4, Fig. 5.5).

A model of memory N predicts the wrench one network step after a pivot ``t`` from the rows
``t - N·s, …, t`` (``s`` = stride, :class:`skill_model.sampler.SubsequenceSampler`), so it can only be scored
where ``t ≥ N·s``. The held-out samples of its training curve are therefore drawn from a different part of
the data for every N: they leave out the first ``N·s`` steps of each demonstration and every demonstration
shorter than ``(N + 1)·s`` — at stride 10 and N = 100, the first 10 s of each demo. Their losses measure
the memory and the samples at once. Here every model is scored on the same pivots: the steps of every held-out
demonstration at which the longest memory compared can predict.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from skill_model.features import WRENCH_DIM, DemoLike, feature_columns, stack_demos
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
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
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
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    pivots = np.asarray(pivots, dtype=np.int64)
    demo_of = np.searchsorted(first, pivots, side="right") - 1
    if pivots.size and (pivots.min() < 0 or pivots.max() >= rows.shape[0]
                        or (pivots - first[demo_of] < memory * stride).any()
                        or (pivots + stride >= first[demo_of] + lengths[demo_of]).any()):
        raise ValueError(f"every pivot needs {memory}·{stride} rows of history and a label {stride} rows later "
                         "inside its own demonstration (skill_model.shared_samples.shared_pivots)")
    standard_in, standard_out = model.standardisers()
    inputs = standard_in.apply(rows)[:, feature_columns(model.config.features)].astype(np.float32)
    labels = standard_out.apply(rows[:, -WRENCH_DIM:]).astype(np.float32)
    offsets = np.arange(-memory, 1, dtype=np.int64) * stride
    device = model.in_mean.device
    was_training = model.training
    model.eval()
    out = np.empty(pivots.shape[0])
    for i in range(0, pivots.shape[0], chunk):
        p = pivots[i : i + chunk]
        seq = torch.from_numpy(inputs[p[:, None] + offsets]).to(device)
        y = torch.from_numpy(labels[p + stride]).to(device)
        params, _ = model(seq)
        if model.config.head == "mdn":
            loss = -mixture_log_prob(params, y)
        else:
            loss = (mixture_mean(params) - y).square().sum(-1)
        out[i : i + chunk] = loss.double().cpu().numpy()
    model.train(was_training)
    return out


def demo_means(values: np.ndarray, demo: np.ndarray, n_demos: int) -> np.ndarray:
    """Mean of ``values (P,)`` per demonstration ``demo (P,)``, ``(n_demos,)``; NaN for a demo without pivots."""
    sums = np.bincount(demo, weights=values, minlength=n_demos)
    counts = np.bincount(demo, minlength=n_demos)
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
