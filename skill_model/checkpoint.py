"""Checkpoints: the model with its standardisation statistics, plus the optimiser and RNG states of a run.

Checkpoints are untrusted input (someone else's file, a copy cut short): they are read with
``torch.load(weights_only=True)``, which only rebuilds tensors and plain containers/numbers/strings and
never runs code from the file, and every field the model needs is checked before it is used. A file that
is corrupt, truncated, foreign or refers to arbitrary Python objects raises :class:`CheckpointError`
saying which. :func:`export_inference_checkpoint` writes the small inference-only form (weights,
standardisation statistics, model config and plain metadata); the results archive ships that form of every
model it keeps (:data:`SHIPPED_NAME`, :func:`trained_model_file`).
"""

from __future__ import annotations

import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from assembly_common.atomic_io import atomic_write_bytes
from skill_model.features import ROW_WIDTH, WRENCH_DIM
from skill_model.model import ModelConfig, SkillModel
from skill_model.standardise import Standardiser

FORMAT_VERSION = 1
#: keys a checkpoint needs to rebuild the model; a training checkpoint adds optimiser/RNG state and the curve
MODEL_KEYS = ("format_version", "model_config", "input_standardiser", "label_standardiser", "model_state")
#: plain metadata an inference checkpoint keeps from its training checkpoint (no optimiser or RNG state)
INFERENCE_META = ("train_config", "iteration", "wall_s")
#: a training run's checkpoint in its folder, and the inference form the results archive keeps beside its results
CHECKPOINT_NAME, SHIPPED_NAME = "checkpoint.pt", "skill.pt"


class CheckpointError(ValueError):
    """A file that is not a readable skill_model checkpoint (corrupt, truncated, foreign or unsafe)."""


def model_payload(model: SkillModel) -> dict[str, Any]:
    """What is needed to rebuild ``model`` without data: config, standardisers and weights (on CPU)."""
    inputs, labels = model.standardisers()
    return {
        "format_version": FORMAT_VERSION,
        "model_config": model.config.to_dict(),
        "input_standardiser": {"mean": inputs.mean.tolist(), "std": inputs.std.tolist()},
        "label_standardiser": {"mean": labels.mean.tolist(), "std": labels.std.tolist()},
        "model_state": {k: v.detach().cpu() for k, v in model.state_dict().items()},
    }


def save_checkpoint(path: str | os.PathLike, payload: dict[str, Any]) -> Path:
    """Write ``payload`` (see :func:`model_payload`, plus training state) atomically with ``torch.save``.

    Saved through a file object, so the archive's inner folder name does not come from the temporary file's
    name: the same payload gives the same bytes (a copied model's shipped form is the same file in git).
    """
    return atomic_write_bytes(path, lambda fh: torch.save(payload, fh))


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint` or :func:`export_inference_checkpoint`.

    Loads with ``weights_only=True`` (tensors and plain data only: no code from the file runs) and checks
    the fields the model needs (:func:`check_payload`).

    Raises:
        FileNotFoundError: no file at ``path``.
        CheckpointError: the file is truncated, corrupt, not a torch file, refers to Python objects other
            than tensors and plain data, or lacks / mistypes a field; the message says which.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no skill checkpoint at {path}")
    damaged = _damaged_record(path)
    if damaged is not None:
        raise CheckpointError(f"{path}: corrupt: the bytes of its record {damaged!r} do not match their checksum")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        # torch wraps the weights-only unpickler's own error; its message says what was refused
        inner = err.__context__ if err.__context__ is not None else err
        why = str(inner).strip().splitlines()[0][:300] if str(inner).strip() else type(inner).__name__
        if "global" in why.lower():
            raise CheckpointError(
                f"{path}: refused: the file refers to Python objects other than tensors and plain data, so "
                f"loading it could run code; expected a skill_model checkpoint ({why})"
            ) from err
        raise CheckpointError(f"{path}: not a readable torch checkpoint (truncated or corrupt, "
                              f"{path.stat().st_size} bytes): {why}") from err
    except (EOFError, RuntimeError, OSError, zipfile.BadZipFile, ValueError, KeyError, IndexError,
            AttributeError, TypeError) as err:
        raise CheckpointError(
            f"{path}: not a readable torch checkpoint (truncated or corrupt, {path.stat().st_size} bytes): "
            f"{type(err).__name__}: {str(err)[:300]}"
        ) from err
    check_payload(payload, str(path))
    return payload


def _damaged_record(path: Path) -> str | None:
    """The first record of the torch zip file at ``path`` whose bytes fail their CRC-32, or None; torch itself reads
    tensor records without checking them, so flipped weights would load. A file that is no zip is left to
    ``torch.load`` to name."""
    try:
        with zipfile.ZipFile(path) as archive:
            return archive.testzip()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError):
        return None


def check_payload(payload: Any, where: str = "checkpoint") -> dict[str, Any]:
    """Check the model fields of a loaded checkpoint (types, shapes, finite values); returns ``payload``.

    Raises:
        CheckpointError: naming the first field that is missing or wrong, with what was expected.
    """
    if not isinstance(payload, dict):
        raise CheckpointError(f"{where}: expected a dict (a skill_model checkpoint), got {type(payload).__name__}")
    if payload.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{where}: not a skill_model checkpoint of format {FORMAT_VERSION} "
                              f"(format_version {payload.get('format_version')!r})")
    missing = [k for k in MODEL_KEYS if k not in payload]
    if missing:
        raise CheckpointError(f"{where}: missing {missing}; a skill_model checkpoint has {list(MODEL_KEYS)}")
    if not isinstance(payload["model_config"], dict):
        raise CheckpointError(f"{where}: model_config must be a dict, got {type(payload['model_config']).__name__}")
    for name, width in (("input_standardiser", ROW_WIDTH), ("label_standardiser", WRENCH_DIM)):
        st = payload[name]
        if not isinstance(st, dict) or set(st) != {"mean", "std"}:
            raise CheckpointError(f"{where}: {name} must be a dict {{mean, std}}, got {st!r:.200}")
        for key in ("mean", "std"):
            try:
                a = np.asarray(st[key], dtype=np.float64)
            except (TypeError, ValueError) as err:
                raise CheckpointError(f"{where}: {name}.{key} must be {width} numbers, got {st[key]!r:.200}") from err
            if a.shape != (width,) or not np.isfinite(a).all():
                raise CheckpointError(f"{where}: {name}.{key} must be {width} finite numbers, got shape {a.shape}")
            if key == "std" and not (a > 0).all():
                raise CheckpointError(f"{where}: {name}.std must be > 0, got {a.tolist()}")
    state = payload["model_state"]
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise CheckpointError(f"{where}: model_state must be a dict of tensors")
    bad = [k for k, v in state.items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        raise CheckpointError(f"{where}: model_state has non-finite weights in {bad[:5]}")
    return payload


def model_from_payload(payload: dict[str, Any], device: torch.device | str = "cpu") -> SkillModel:
    """Rebuild the :class:`SkillModel` of a checkpoint payload on ``device``, in eval mode.

    Raises:
        CheckpointError: the config is not a valid :class:`ModelConfig`, or the weights do not fit it.
    """
    check_payload(payload)
    try:
        cfg = ModelConfig(**payload["model_config"])
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"checkpoint: model_config {payload['model_config']!r:.300} is not a valid "
                              f"ModelConfig: {err}") from err
    inputs = Standardiser(**{k: np.asarray(v, dtype=np.float64) for k, v in payload["input_standardiser"].items()})
    labels = Standardiser(**{k: np.asarray(v, dtype=np.float64) for k, v in payload["label_standardiser"].items()})
    model = SkillModel(cfg, inputs, labels)
    try:
        model.load_state_dict(payload["model_state"])
    except RuntimeError as err:
        raise CheckpointError(f"checkpoint: the weights do not fit model_config {cfg.to_dict()}: "
                              f"{str(err)[:400]}") from err
    return model.to(device).eval()


def export_inference_checkpoint(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Write the inference-only form of the checkpoint ``src`` to ``dst``, atomically.

    ``dst`` keeps the model weights, the standardisation statistics, the model config and plain metadata
    (``train_config``, ``iteration``, ``wall_s``; ``kind = "inference"``) and drops the optimiser, RNG
    states and curve, so it is a fraction of the size and reveals nothing of the run but the model.
    :func:`load_skill_model` and :meth:`skill_model.policy.SkillPolicy.from_checkpoint` read it (with
    ``weights_only=True``); it cannot be resumed.

    Returns:
        ``dst`` as a ``Path``.
    Raises:
        CheckpointError: ``src`` is not a valid checkpoint (see :func:`load_checkpoint`).
    """
    payload = load_checkpoint(src)
    model_from_payload(payload)  # the weights must fit the config before anything is written
    out: dict[str, Any] = {k: payload[k] for k in MODEL_KEYS}
    out["model_state"] = {k: v.detach().cpu().clone() for k, v in payload["model_state"].items()}
    out.update({k: payload[k] for k in INFERENCE_META if k in payload})
    out["kind"] = "inference"
    return save_checkpoint(dst, out)


def trained_model_file(folder: str | os.PathLike) -> Path | None:
    """The checkpoint of the run in ``folder``: its training :data:`CHECKPOINT_NAME`, else the inference form
    :data:`SHIPPED_NAME` that a results archive restored there (``reproduction.archive``), else None."""
    for name in (CHECKPOINT_NAME, SHIPPED_NAME):
        if (Path(folder) / name).is_file():
            return Path(folder) / name
    return None


def load_skill_model(path: str | os.PathLike, device: torch.device | str = "cpu") -> SkillModel:
    """The trained :class:`SkillModel` stored in the checkpoint at ``path``, on ``device``, in eval mode."""
    return model_from_payload(load_checkpoint(path), device)
