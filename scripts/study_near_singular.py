"""Thesis Fig. 5.12 / 5.13: relative manipulability / instability near singularities (PSO).

    python scripts/study_near_singular.py                          # full size, all three robots
    python scripts/study_near_singular.py --config-name study_near_singular_smoke   # small and fast
Writes results.json, CSVs and PNGs into the Hydra run folder (outputs/study_near_singular/<time>/).
"""

import json

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="study_near_singular", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    from fdcc_batched.studies.common import make_config
    from fdcc_batched.studies.near_singular import NearSingularConfig, run

    out_dir = HydraConfig.get().runtime.output_dir
    results = run(make_config(NearSingularConfig, OmegaConf.to_container(cfg, resolve=True)), out_dir)
    print(json.dumps(results, indent=1)[:4000])
    print(f"results in {out_dir}")


if __name__ == "__main__":
    main()
