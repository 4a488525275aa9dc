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


def small_png_copy(src: str | Path, dst: str | Path, max_width: int = 760) -> Path:
    """Copy a PNG scaled down to ``max_width`` pixels and palette-quantised (a few tens of kB), for pages and
    archives kept in the repository; written atomically, returns ``dst``."""
    from PIL import Image

    with Image.open(src) as im:
        im = im.convert("RGB")
        if im.width > max_width:
            im = im.resize((max_width, round(im.height * max_width / im.width)), Image.LANCZOS)
        im = im.quantize(colors=128)
        return atomic_write_bytes(dst, lambda fh: im.save(fh, format="PNG", optimize=True))
