"""Learning curves: CSV, PNG and the time-to-plateau figure."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from assembly_common.atomic_io import atomic_write_text
from assembly_common.plotting import pyplot, save_figure

COLUMNS = ("iteration", "train_loss", "eval_loss", "eval_mse", "wall_s")


def write_curve_csv(rows: Sequence[Mapping[str, float]], path: str | os.PathLike) -> Path:
    """One row per evaluation with :data:`COLUMNS`, written atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return atomic_write_text(path, buf.getvalue())


def read_curve_csv(path: str | os.PathLike) -> list[dict[str, float]]:
    """Inverse of :func:`write_curve_csv`."""
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def plot_curves(
    curves: Mapping[str, Sequence[Mapping[str, float]]], path: str | os.PathLike, ylabel: str = "held-out NLL"
) -> Path:
    """Held-out loss over iterations, one line per named curve (as Fig. 5.4–5.7 top), saved as PNG."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, rows in curves.items():
        ax.plot([r["iteration"] for r in rows], [r["eval_loss"] for r in rows], label=label)
    ax.set_xlabel("iteration")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path, dpi=120, tight=False)


def plateau_index(values: Sequence[float], fraction: float = 0.95) -> int:
    """Index of the first value that has achieved ``fraction`` of the total improvement ``values[0] - min``.

    This is the "plateau" of a learning curve: later evaluations improve it by less than ``1 - fraction``
    of what the whole run gained.
    """
    if len(values) == 0:
        raise ValueError("empty learning curve")
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction must lie in (0, 1]; got {fraction}")
    first, best = values[0], min(values)
    target = first - fraction * (first - best)
    return next(i for i, v in enumerate(values) if v <= target)


def time_to_plateau(rows: Sequence[Mapping[str, float]], fraction: float = 0.95) -> tuple[float, float]:
    """``(wall_s, iteration)`` of the curve's :func:`plateau_index` on ``eval_loss``."""
    i = plateau_index([r["eval_loss"] for r in rows], fraction)
    return rows[i]["wall_s"], rows[i]["iteration"]
