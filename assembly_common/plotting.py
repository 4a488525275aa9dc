"""Headless plotting: pyplot on the Agg backend (no display needed) and atomic PNG files."""

from __future__ import annotations

from pathlib import Path

from assembly_common.atomic_io import atomic_write_bytes


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend, imported on first use (plots are never on a hot path)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int = 130, tight: bool = True) -> Path:
    """Save a matplotlib figure as PNG to ``path`` atomically and close it; returns ``path``."""
    try:
        return atomic_write_bytes(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi,
                                                               bbox_inches="tight" if tight else None))
    finally:
        pyplot().close(fig)
