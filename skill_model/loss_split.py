"""The held-out loss split into the steps where the person pushes and those where they let go (section 5.1).

The simulated people let go of the device now and then (the demonstrator's pause: hesitation, and on reaching
a waypoint), and the recorded wrench is then exactly zero. A mixture with a component at that point scores
such a label near its σ floor, tens of nats below any pushing step, so the mean over all steps that the
training curves report (Fig. 5.4-5.6) adds two very different quantities: how well a model predicts the push,
and how confidently it predicts that the person stays let go. :func:`score_sweep` scores every model of a sweep
on the same held-out steps (:func:`skill_model.shared_samples.shared_pivots`) and reports the kinds apart.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from skill_model.checkpoint import load_checkpoint, model_from_payload, trained_model_file
from skill_model.features import DemoLike
from skill_model.jobs import held_out_demos
from skill_model.shared_samples import demo_means, pivot_losses, shared_pivots

#: the losses reported per model: over all steps, over the pushing steps, over the let-go steps
KINDS = ("loss", "push_loss", "let_go_loss")


def let_go_labels(demos: Sequence[DemoLike], pivots: np.ndarray, stride: int) -> np.ndarray:
    """Whether the label of each of ``pivots (P,)`` (the wrench ``stride`` steps later) is exactly zero, ``(P,)`` bool.

    A recorded wrench is exactly zero where the person has let go of the device (the demonstrator's pause:
    hesitation, and on reaching a waypoint); a pushing hand, with its tremor, never gives an exact zero. A mixture
    with a component at that point scores such labels near its σ floor (tens of nats below any pushing step),
    so a mean over all steps mixes two very different quantities.
    """
    f_h = np.concatenate([np.asarray(d.f_h) for d in demos])
    return (f_h[np.asarray(pivots, dtype=np.int64) + stride] == 0.0).all(axis=1)


def _sweep_models(sweep: Path) -> dict[tuple[str, int], Path]:
    """A sweep's trained models ``{(model, seed): checkpoint}``, laid out ``seed_<s>/<model>/checkpoint.pt`` (or the
    archive's ``skill.pt``, :func:`skill_model.checkpoint.trained_model_file`)."""
    found = {}
    for folder in sorted(sweep.glob("seed_*/*/")):
        seed, checkpoint = re.fullmatch(r"seed_(\d+)", folder.parent.name), trained_model_file(folder)
        if seed and checkpoint is not None:
            found[folder.name, int(seed.group(1))] = checkpoint
    if not found:
        raise FileNotFoundError(f"{sweep} holds no trained model (seed_<s>/<model>/checkpoint.pt or skill.pt)")
    return found


def _model_order(names: set[str]) -> list[str]:
    """Models by their swept value, numerically where every value is a number (``k_2`` before ``k_16``)."""
    value = {n: n.split("_", 1)[-1] for n in names}
    try:
        return sorted(names, key=lambda n: float(value[n]))
    except ValueError:
        return sorted(names)


def _demo_weighted(loss: np.ndarray, demo: np.ndarray, n_demos: int, mask: np.ndarray) -> float:
    """Mean of ``loss (P,)`` over the pivots in ``mask``, each demo weighted alike (as the training sampler draws
    them); a demo without such pivots is left out, and no such pivot at all gives NaN."""
    if not mask.any():
        return float("nan")
    return float(demo_means(loss[mask], demo[mask], n_demos)[np.unique(demo[mask])].mean())


def score_sweep(sweep: Path, step: int, device: str = "cpu") -> tuple[list[list], dict]:
    """Every model of ``sweep`` (``seed_<s>/<model>/checkpoint.pt``) on the same held-out steps, split by label kind.

    The steps are the pivots every ``step`` recorded steps that the sweep's longest memory allows, in the held-out
    demonstrations all its models were trained against (:func:`skill_model.jobs.held_out_demos`). Each loss is
    :func:`skill_model.shared_samples.pivot_losses`' (NLL for a mixture, squared error for an MSE head), averaged per
    held-out demo and then over demos; a demo without steps of a kind is left out of that kind's mean.

    Returns:
        rows: per model and seed ``[sweep, model, seed, head, loss, push_loss, let_go_loss]``.
        summary: ``pivots``, ``held_out_demos``, ``memory``, ``stride``, ``let_go_share`` (of the pivots) and
            ``models``: per model, in the order of its swept value, the means over seeds of :data:`KINDS`, its head
            and its number of seeds.
    """
    models = _sweep_models(sweep)
    valid = held_out_demos([checkpoint.parent for checkpoint in models.values()])
    payloads = {key: load_checkpoint(checkpoint) for key, checkpoint in models.items()}
    strides = {p["model_config"]["stride"] for p in payloads.values()}
    if len(strides) != 1:
        raise ValueError(f"{sweep}: the models run at different strides {sorted(strides)}; pivots cannot be shared")
    stride = strides.pop()
    memory = {key: int(p["train_config"]["memory"]) for key, p in payloads.items()}
    lengths = np.array([len(d.x) for d in valid])
    pivots, demo = shared_pivots(lengths, max(memory.values()), stride, step)
    if pivots.size == 0:
        raise ValueError(f"{sweep}: no held-out demonstration is longer than N = {max(memory.values())} network steps")
    let_go = let_go_labels(valid, pivots, stride)
    masks = {"loss": np.ones_like(let_go), "push_loss": ~let_go, "let_go_loss": let_go}
    rows, per_model, heads = [], {}, {}
    for key in sorted(payloads, key=lambda k: (k[1], k[0])):
        model = model_from_payload(payloads[key], device)
        loss = pivot_losses(model, memory[key], valid, pivots)
        means = {kind: _demo_weighted(loss, demo, len(valid), m) for kind, m in masks.items()}
        rows.append([sweep.name, key[0], key[1], model.config.head, *(means[k] for k in KINDS)])
        per_model.setdefault(key[0], []).append(means)
        heads[key[0]] = model.config.head
        print(f"{sweep.name} {key[0]} seed {key[1]}: " + ", ".join(f"{k} {means[k]:.3f}" for k in KINDS), flush=True)
    summary = {
        "pivots": int(pivots.size), "held_out_demos": len(valid), "memory": max(memory.values()), "stride": stride,
        "let_go_share": float(let_go.mean()),
        "models": {name: {**{k: float(np.mean([m[k] for m in per_model[name]])) for k in KINDS},
                          "head": heads[name], "seeds": len(per_model[name])} for name in _model_order(set(per_model))},
    }
    return rows, summary
