"""Result files of the control experiments (results.json, CSV), written atomically (``warp_assembly.atomic_io``)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from warp_assembly.atomic_io import atomic_write_text


def write_json(path: str | Path, data: dict) -> None:
    """Write ``data`` as indented JSON, atomically (temp file + ``os.replace``)."""
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True))


def write_csv(path: str | Path, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length 1-D ``columns`` (name → values) as a CSV with a header, atomically."""
    arrays = {k: np.asarray(v).reshape(-1) for k, v in columns.items()}
    lengths = {len(v) for v in arrays.values()}
    if len(lengths) != 1:
        raise ValueError(f"CSV columns must have equal lengths, got { {k: len(v) for k, v in arrays.items()} }")

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(list(arrays))
    w.writerows(zip(*(v.tolist() for v in arrays.values())))
    atomic_write_text(path, buf.getvalue())
