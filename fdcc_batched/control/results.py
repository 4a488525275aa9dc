"""Atomic result files of the control experiments (results.json, CSV)."""

from __future__ import annotations

import csv
import json
import os
import tempfile
from pathlib import Path

import numpy as np


def _atomic(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def write_json(path: str | Path, data: dict) -> None:
    """Write ``data`` as indented JSON, atomically (temp file + ``os.replace``)."""
    _atomic(Path(path), lambda fh: json.dump(data, fh, indent=2, sort_keys=True))


def write_csv(path: str | Path, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length 1-D ``columns`` (name → values) as a CSV with a header, atomically."""
    arrays = {k: np.asarray(v).reshape(-1) for k, v in columns.items()}
    lengths = {len(v) for v in arrays.values()}
    if len(lengths) != 1:
        raise ValueError(f"CSV columns must have equal lengths, got { {k: len(v) for k, v in arrays.items()} }")

    def write(fh):
        w = csv.writer(fh)
        w.writerow(list(arrays))
        w.writerows(zip(*(v.tolist() for v in arrays.values())))

    _atomic(Path(path), write)
