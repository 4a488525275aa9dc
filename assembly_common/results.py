"""Result files (JSON, CSV) of experiments, studies and evaluations, written atomically."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from assembly_common.atomic_io import atomic_write_text


def write_json(path: str | Path, data, sort_keys: bool = False) -> Path:
    """Write ``data`` as indented JSON to ``path``, atomically; returns ``path``."""
    return atomic_write_text(path, json.dumps(data, indent=2, sort_keys=sort_keys))


def is_evaluated(folder: str | Path) -> bool:
    """Whether ``folder`` holds a finished closed-loop evaluation: a ``results.json`` with a ``success_rate``.

    ``scripts/eval_skill.py`` writes that file last, so it marks a sweep model evaluated; the content check also
    rejects the training-only ``results.json`` that code before the ``train_results.json`` split left in a model
    killed during its evaluation (or an unreadable, half-copied file), which must be evaluated again.
    """
    path = Path(folder) / "results.json"
    try:
        results = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(results, dict) and "success_rate" in results


def write_csv(path: str | Path, header: Sequence[str], rows: Iterable[Sequence]) -> Path:
    """Write a CSV with one ``header`` row and then ``rows``, atomically; returns ``path``."""
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(header)
    writer.writerows(rows)
    return atomic_write_text(path, text.getvalue())


def write_columns_csv(path: str | Path, columns: Mapping[str, np.ndarray]) -> Path:
    """Write equal-length 1-D ``columns`` (name → values) as a CSV with a header, atomically."""
    arrays = {k: np.asarray(v).reshape(-1) for k, v in columns.items()}
    lengths = {len(v) for v in arrays.values()}
    if len(lengths) != 1:
        raise ValueError(f"CSV columns must have equal lengths, got { {k: len(v) for k, v in arrays.items()} }")
    return write_csv(path, list(arrays), zip(*(v.tolist() for v in arrays.values())))
