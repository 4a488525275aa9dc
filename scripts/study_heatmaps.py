"""Thesis Fig. 5.9: mean / std heat maps of the Cartesian -> Cartesian mappings.

    python scripts/study_heatmaps.py                          # full size, all three robots
    python scripts/study_heatmaps.py --config-name study_heatmaps_smoke   # small and fast
Writes results.json, CSVs and PNGs into the Hydra run folder (outputs/study_heatmaps/<time>/).
"""

import json

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="study_heatmaps", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    from fdcc_batched.studies.common import make_config
    from fdcc_batched.studies.heatmaps import HeatmapConfig, run

    out_dir = HydraConfig.get().runtime.output_dir
    results = run(make_config(HeatmapConfig, OmegaConf.to_container(cfg, resolve=True)), out_dir)
    print(json.dumps(results, indent=1)[:4000])
    print(f"results in {out_dir}")


if __name__ == "__main__":
    main()
