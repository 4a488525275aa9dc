"""Contact-stability map of FDCC force control: largest stable ``K_P`` vs control rate and contact stiffness.

One batch of ``n_gains x n_stiffness`` UR10s per rate presses on a stiff surface; each robot is classified
(stable / settling / unstable / no_contact) and the simulated boundary is set against the linear theory
(:mod:`fdcc_batched.experiments.stability_map` says how). Writes results.json, stability.csv, classes.csv and
stability_map.png.

    python scripts/exp_stability_map.py [smoke=true]
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="control/stability_map", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    from fdcc_batched.experiments.stability_map import StabilityMapConfig, run
    from fdcc_batched.studies.common import make_config

    config = make_config(StabilityMapConfig, OmegaConf.to_container(cfg, resolve=True))
    results = run(config, HydraConfig.get().runtime.output_dir)
    print({k: (v["class_counts"], round(v["median_ratio_to_theory"], 3)) for k, v in results.items() if k.endswith("Hz")})


if __name__ == "__main__":
    main()
