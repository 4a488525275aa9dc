"""Train a skill model on a demonstration dataset (thesis sections 3.3.3-3.3.4).

    python scripts/train_skill.py dataset=data/toy.hdf5 skill=lstm_mdn skill.k=8 train.memory=25

Writes checkpoint.pt, curve.csv, curve.png and results.json into the Hydra run folder; the last stdout
line is results.json as one JSON object. Re-launching into the same folder (hydra.run.dir=...) resumes.
The job itself is :func:`skill_model.jobs.train_job`.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from assembly_common.results import write_json
from assembly_common.warp_runtime import init_warp
from skill_model.jobs import train_job


@hydra.main(config_path="../configs", config_name="train_skill", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    results = train_job(cfg, out_dir)
    write_json(out_dir / "results.json", results)
    print(json.dumps(results))


if __name__ == "__main__":
    main()
