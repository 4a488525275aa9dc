"""Train a skill model on a demonstration dataset (thesis sections 3.3.3-3.3.4).

    python scripts/train_skill.py dataset=data/toy.hdf5 skill=lstm_mdn skill.k=8 train.memory=25

Writes checkpoint.pt, curve.csv, curve.png and results.json into the Hydra run folder; the last stdout
line is results.json as one JSON object. Re-launching into the same folder (hydra.run.dir=...) resumes.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.atomic_io import atomic_write_text
from skill_model import (
    ModelConfig,
    TrainConfig,
    budget_for_k,
    count_parameters,
    time_to_plateau,
    train,
    units_for_budget,
)
from skill_model.features import n_inputs, parse_features
from warp_assembly.demos.dataset import DemoDataset, load_demos


def select_demos(data: DemoDataset, train_mask: str, valid_mask: str) -> tuple[list, list]:
    """``(train demos, held-out demos)`` of a dataset by filter keys.

    ``train_mask`` is one filter key or a union ``"q0_q1+q1_q2"``; demos of ``valid_mask`` are always
    removed from it, so that the quartile masks (computed over both splits) never leak held-out demos.
    """
    names = [m.strip() for m in train_mask.split("+")]
    for name in [*names, valid_mask]:
        if name not in data.masks:
            raise ValueError(f"no filter key {name!r} in the dataset; it has {sorted(data.masks)}")
    held_out = set(data.masks[valid_mask])
    chosen = set().union(*(data.masks[n] for n in names)) - held_out
    train_demos = [d for k, d in zip(data.keys, data.demos) if k in chosen]
    valid_demos = [d for k, d in zip(data.keys, data.demos) if k in held_out]
    if not train_demos or not valid_demos:
        raise ValueError(f"train mask {train_mask!r} minus {valid_mask!r} leaves {len(train_demos)} demos and "
                         f"{valid_mask!r} has {len(valid_demos)}; both must be non-empty")
    return train_demos, valid_demos


@hydra.main(config_path="../configs", config_name="train_skill", version_base=None)
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(int(cfg.threads))
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    sk = cfg.skill
    features = parse_features(sk.features)
    budget = budget_for_k(sk.k, sk.param_budget, {int(k): int(v) for k, v in sk.budget_exceptions.items()})
    units = int(sk.units) if sk.units is not None else units_for_budget(budget, sk.cell, sk.head, sk.k, n_inputs(features))
    model_cfg = ModelConfig(cell=sk.cell, head=sk.head, units=units, k=sk.k, features=features,
                            dropout=sk.dropout, sigma_floor=sk.sigma_floor, stride=sk.stride)
    train_cfg = TrainConfig(**OmegaConf.to_container(cfg.train), seed=int(cfg.seed), device=str(cfg.device))
    dataset = Path(hydra.utils.to_absolute_path(cfg.dataset))
    train_demos, valid_demos = select_demos(load_demos(dataset), str(cfg.train_mask), str(cfg.valid_mask))
    result = train(model_cfg, train_demos, valid_demos, train_cfg, out_dir, resume=bool(cfg.resume),
                   progress=bool(cfg.progress))
    curve = result.curve
    trained = [r for r in curve if r["iteration"] > 0]
    plateau_s, plateau_it = time_to_plateau(curve)
    wall = curve[-1]["wall_s"]
    results = {
        "dataset": str(dataset),
        "train_mask": str(cfg.train_mask),
        "train_demos": len(train_demos),
        "valid_demos": len(valid_demos),
        "model": model_cfg.to_dict(),
        "parameters": count_parameters(sk.cell, sk.head, model_cfg.n_inputs, units, sk.k),
        "memory": train_cfg.memory,
        "iterations": int(curve[-1]["iteration"]),
        "final_eval_loss": curve[-1]["eval_loss"],
        "best_eval_loss": min(r["eval_loss"] for r in curve),
        "final_eval_mse": curve[-1]["eval_mse"],
        "loss": "nll" if sk.head == "mdn" else "mse",
        "time_to_plateau_s": plateau_s,
        "plateau_iteration": plateau_it,
        "iterations_per_s": curve[-1]["iteration"] / wall if trained and wall > 0 else None,
        "stopped_early": result.stopped_early,
        "wall_s": wall,
        "checkpoint": str(result.checkpoint),
        "curve_csv": str(result.curve_csv),
        "curve_png": str(result.curve_png),
    }
    atomic_write_text(out_dir / "results.json", json.dumps(results, indent=2))
    print(json.dumps(results))


if __name__ == "__main__":
    main()
