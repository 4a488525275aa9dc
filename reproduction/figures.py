"""The figure of each section-5.1 finding: learning curves with seed bands, success rates with intervals."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from assembly_common.plotting import pyplot, save_figure
from reproduction.stats import Rate


def plot_sweep_summary(title: str, label: str, values: Sequence[str], curves: dict[str, list[list[dict]]],
                       rates: dict[str, dict[str, Rate]], path: Path) -> Path:
    """Top: held-out loss over iterations per swept value, mean over seeds with a min-max band.

    Bottom: success rate per value with its 95 % interval, one marker per evaluation (``rates[evaluation][value]``,
    e.g. ``"12s"``, ``"20s"``, ``"fixed 12s"``). ``curves[value]`` holds one curve (rows with ``iteration`` and
    ``eval_loss``) per training seed; with no curves at all only the bottom panel is drawn. Written atomically as
    PNG; returns ``path``.
    """
    plt = pyplot()
    trained = any(c for runs in curves.values() for c in runs)
    width_in = max(6.0, 0.9 * len(values) + 3)
    if trained:
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(width_in, 7))
    else:  # evaluations of models trained elsewhere: no curves to draw
        fig, bottom = plt.subplots(figsize=(width_in, 3.8))
        bottom.set_title(title)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, v in enumerate(values if trained else []):
        runs = [c for c in curves.get(v, []) if c]
        if not runs:
            continue
        n = min(len(c) for c in runs)
        it = np.array([float(r["iteration"]) for r in runs[0][:n]])
        loss = np.array([[float(r["eval_loss"]) for r in c[:n]] for c in runs])
        color = colors[i % len(colors)]
        top.plot(it, loss.mean(0), color=color, label=f"{label}={v}" + (f" ({len(runs)} seeds)" if len(runs) > 1 else ""))
        if len(runs) > 1:
            top.fill_between(it, loss.min(0), loss.max(0), color=color, alpha=0.2)
    if trained:
        top.set(xlabel="iteration", ylabel="held-out loss", title=title)
        top.legend(fontsize=7)
    x = np.arange(len(values))
    width = 0.8 / max(len(rates), 1)
    for j, (name, by_value) in enumerate(rates.items()):
        pos = x - 0.4 + width * (j + 0.5)
        val = np.array([by_value[v].value if v in by_value else np.nan for v in values])
        lo = np.array([by_value[v].low if v in by_value else np.nan for v in values])
        hi = np.array([by_value[v].high if v in by_value else np.nan for v in values])
        bottom.errorbar(pos, 100 * val, yerr=100 * np.abs(np.stack([val - lo, hi - val])), fmt="o", capsize=3,
                        label=name)
    bottom.set_xticks(x, [str(v) for v in values], fontsize=8)
    bottom.set(xlabel=label, ylabel="success [%] (95 % interval)", ylim=(-2, 102))
    bottom.legend(fontsize=7)
    bottom.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
