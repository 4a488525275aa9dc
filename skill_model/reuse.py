"""Taking over a model trained already: the same training inputs give the same model, so a sweep need not train it
twice.

Several section-5.1 sweeps hold the same model: the k sweep's k = 4 (N = 25) is also the features sweep's
``x,x_dot,f_h``, the quality sweep's ``train``, the baselines' ``lstm_mdn`` and the noise sweep's 0.0, per seed and
operator family. Training is deterministic (every random stream is seeded, :func:`skill_model.training.train`),
so a run whose :func:`training_identity` equals a finished one's would reproduce its checkpoint bit for bit;
``train_job`` with ``reuse_trained=FOLDER`` copies that checkpoint instead (:func:`adopt`) and records where from.
The closed-loop evaluation is seeded too: the same model under the same :func:`evaluation_settings` gives the same
rollouts to the bit, so ``eval_job`` copies the source's evaluation as well (:func:`take_over_evaluation`).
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
from omegaconf import DictConfig, OmegaConf

from skill_model.checkpoint import load_checkpoint
from skill_model.features import DemoLike
from skill_model.model import ModelConfig
from skill_model.training import TrainConfig

#: the files of a finished training run that a run taking it over needs (``checkpoint.pt`` last: it marks the take-over)
TRAINED_FILES = ("curve.csv", "curve.png", "checkpoint.pt")
#: the files that record a finished training run's identity (a sweep model's, a ``train_skill.py`` run's)
RECORDS = ("train_results.json", "results.json")
#: the keys of an eval_skill config that a skill's closed-loop result depends on besides the model itself
EVALUATION_KEYS = ("task", "eval", "seed", "device", "threads")
#: raise it when the evaluation changes what it measures or records for the same settings: an evaluation recorded
#: under another format is run again, not copied
EVALUATION_FORMAT = 1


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


def evaluation_settings(cfg: DictConfig) -> dict:
    """What a skill's closed-loop evaluation depends on besides the model: ``cfg``'s :data:`EVALUATION_KEYS`
    (resolved) and the :data:`EVALUATION_FORMAT`. ``results.json`` records it as ``"evaluation"``."""
    return {"format": EVALUATION_FORMAT,
            **{k: OmegaConf.to_container(cfg[k], resolve=True) if OmegaConf.is_config(cfg[k]) else cfg[k]
               for k in EVALUATION_KEYS}}


def take_over_evaluation(src: str | os.PathLike, out_dir: str | os.PathLike, settings: dict,
                         identity: str) -> dict | None:
    """Copy the evaluation in ``src`` (a model folder whose checkpoint ``out_dir`` took over, :func:`adopt`) into
    ``out_dir`` when it was made under the same ``settings`` (:func:`evaluation_settings`) of a model with the same
    training ``identity``: every file its ``results.json`` names in its folder, each atomically; returns that record
    with its paths moved to ``out_dir`` (the caller sets its own ``train`` and writes it), or None (nothing copied)
    when there is no such evaluation there.
    """
    src, out_dir = Path(src), Path(out_dir)
    try:
        record = json.loads((src / "results.json").read_text())
    except (OSError, ValueError):
        return None  # not evaluated (results.json is written last, atomically)
    if not (isinstance(record, dict) and "success_rate" in record and record.get("evaluation") == settings
            and (record.get("train") or {}).get("identity") == identity):
        return None
    # the folder the paths were recorded in: the folder may have moved since, so files are found by name in src
    recorded = str(Path(record["rollouts_csv"]).parent) + os.sep
    names = []

    def moved(value):
        if isinstance(value, dict):
            return {k: moved(v) for k, v in value.items()}
        if isinstance(value, list):
            return [moved(v) for v in value]
        if isinstance(value, str) and value.startswith(recorded):
            names.append(value[len(recorded):])
            return str(out_dir / names[-1])
        return value

    taken = moved({k: v for k, v in record.items() if k not in ("train", "checkpoint")})
    if not all((src / name).is_file() for name in names):
        return None  # a file lost since (say, a model's figures, which the results archive does not keep)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in names:
        tmp = out_dir / f".{name}.adopting"
        shutil.copy2(src / name, tmp)
        os.replace(tmp, out_dir / name)
    return taken
