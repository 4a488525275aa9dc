"""Taking over a model trained already: the same training inputs give the same model, so a sweep need not train it
twice.

Several section-5.1 sweeps hold the same model: the k sweep's k = 4 (N = 25) is also the features sweep's
``x,x_dot,f_h``, the quality sweep's ``train``, the baselines' ``lstm_mdn`` and the noise sweep's 0.0, per seed and
operator family. Training is deterministic (every random stream is seeded, :func:`skill_model.training.train`),
so a run whose :func:`training_identity` equals a finished one's would reproduce its checkpoint bit for bit;
``train_job`` with ``reuse_trained=FOLDER`` copies that checkpoint instead (:func:`adopt`) and records where from.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from skill_model.checkpoint import load_checkpoint
from skill_model.features import DemoLike
from skill_model.model import ModelConfig
from skill_model.training import TrainConfig

#: the files of a finished training run that a run taking it over needs (``checkpoint.pt`` last: it marks the take-over)
TRAINED_FILES = ("curve.csv", "curve.png", "checkpoint.pt")
#: the files that record a finished training run's identity (a sweep model's, a ``train_skill.py`` run's)
RECORDS = ("train_results.json", "results.json")


def training_identity(model_config: ModelConfig, train_config: TrainConfig, train_demos: Sequence[DemoLike],
                      valid_demos: Sequence[DemoLike], threads: int) -> str:
    """A hex digest of everything a training run's result depends on: the model and training configs (seed,
    iterations and device included), the torch thread count (it can change float sums), and the bytes of every
    training and held-out demonstration's ``x``, ``x_dot``, ``f_h`` and ``t`` in order — so the same dataset
    recorded anew on another machine is recognised, and any other change of data or masks is not."""
    h = hashlib.sha256()
    h.update(json.dumps({"model": model_config.to_dict(), "train": asdict(train_config), "threads": int(threads),
                         "demos": [len(train_demos), len(valid_demos)]}, sort_keys=True).encode())
    for demo in [*train_demos, *valid_demos]:
        for name in ("x", "x_dot", "f_h", "t"):
            a = np.ascontiguousarray(getattr(demo, name))
            h.update(f"{name}{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
    return h.hexdigest()


def find_trained(root: str | os.PathLike, identity: str,
                 exclude: str | os.PathLike | None = None) -> tuple[Path, dict] | None:
    """``(folder, record)`` of a finished training run below ``root`` with this ``identity`` and its checkpoint
    there, or None; ``exclude`` (the run's own folder) is skipped. A record without an identity (older code)
    never matches."""
    root, skip = Path(root), Path(exclude).resolve() if exclude is not None else None
    if not root.is_dir():
        return None
    for name in RECORDS:
        for record in sorted(root.rglob(name)):
            folder = record.parent
            if folder.resolve() == skip or not all((folder / f).is_file() for f in TRAINED_FILES):
                continue
            try:
                found = json.loads(record.read_text())
            except (OSError, ValueError):
                continue  # unreadable (records are written atomically): not a finished run's
            if isinstance(found, dict) and found.get("identity") == identity:
                return folder, found
    return None


def adopt(src: str | os.PathLike, out_dir: str | os.PathLike, iterations: int) -> None:
    """Copy a finished run's :data:`TRAINED_FILES` from ``src`` into ``out_dir``, each file atomically and the
    checkpoint last, so a kill leaves either no checkpoint (the take-over starts again) or the whole run.

    Raises:
        RuntimeError: the checkpoint is not at the ``iterations`` its record gives (the run was resumed for
            longer since, and is training on): nothing is taken over.
    """
    src, out_dir = Path(src), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in TRAINED_FILES:
        tmp = out_dir / f".{name}.adopting"
        shutil.copy2(src / name, tmp)
        if name == "checkpoint.pt" and load_checkpoint(tmp)["iteration"] != iterations:
            tmp.unlink()
            raise RuntimeError(f"{src / name} is not at iteration {iterations} as its record says: a run still "
                               "training there cannot be taken over")
        os.replace(tmp, out_dir / name)
