"""Result files of the studies (JSON, CSV, PNG), written atomically (``warp_assembly.atomic_io``)."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Iterable, Sequence

from warp_assembly.atomic_io import atomic_write_bytes


def write_json(path: Path, obj) -> Path:
    """Write ``obj`` as indented JSON."""
    return atomic_write_bytes(path, lambda fh: fh.write(json.dumps(obj, indent=2, sort_keys=False).encode()))


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence]) -> Path:
    """Write a CSV with ``header`` and ``rows``."""
    def write(fh):
        import io

        text = io.StringIO()
        writer = csv.writer(text)
        writer.writerow(header)
        writer.writerows(rows)
        fh.write(text.getvalue().encode())

    return atomic_write_bytes(path, write)


def save_figure(fig, path: Path, dpi: int = 130) -> Path:
    """Save a matplotlib figure as PNG and close it."""
    import matplotlib.pyplot as plt

    try:
        return atomic_write_bytes(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi, bbox_inches="tight"))
    finally:
        plt.close(fig)
