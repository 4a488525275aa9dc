"""Checkpoints: the model with its standardisation statistics, plus the optimiser and RNG states of a run."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch

from warp_assembly.atomic_io import atomic_write
from skill_model.model import ModelConfig, SkillModel
from skill_model.standardise import Standardiser

FORMAT_VERSION = 1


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
    """Write ``payload`` (see :func:`model_payload`, plus training state) atomically with ``torch.save``."""
    return atomic_write(path, lambda tmp: torch.save(payload, tmp))


def load_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`; raises with a clear message if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no skill checkpoint at {path}")
    payload = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(payload, dict) or payload.get("format_version") != FORMAT_VERSION:
        got = payload.get("format_version") if isinstance(payload, dict) else type(payload).__name__
        raise ValueError(f"{path} is not a skill_model checkpoint of format {FORMAT_VERSION} (got {got!r})")
    return payload


def model_from_payload(payload: dict[str, Any], device: torch.device | str = "cpu") -> SkillModel:
    """Rebuild the :class:`SkillModel` of a checkpoint payload on ``device``, in eval mode."""
    cfg = ModelConfig(**payload["model_config"])
    inputs = Standardiser(**{k: np.asarray(v) for k, v in payload["input_standardiser"].items()})
    labels = Standardiser(**{k: np.asarray(v) for k, v in payload["label_standardiser"].items()})
    model = SkillModel(cfg, inputs, labels)
    model.load_state_dict(payload["model_state"])
    return model.to(device).eval()


def load_skill_model(path: str | os.PathLike, device: torch.device | str = "cpu") -> SkillModel:
    """The trained :class:`SkillModel` stored in the checkpoint at ``path``, on ``device``, in eval mode."""
    return model_from_payload(load_checkpoint(path), device)
