"""Fig. 5.18: compliant sliding of a UR10 on a hard surface, normal force reference 20 N, friction visible.

Writes results.json (normal-force tracking while sliding, friction ratio, slide distance), forces.csv and
fig5_18.png (measured sensor forces over time).

    python scripts/exp_fig5_18_sliding.py [smoke=true]
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="control/fig5_18", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    from fdcc_batched.experiments.sliding import SlidingConfig, run
    from fdcc_batched.studies.common import make_config

    config = make_config(SlidingConfig, OmegaConf.to_container(cfg, resolve=True))
    results = run(config, HydraConfig.get().runtime.output_dir)
    print(results)


if __name__ == "__main__":
    main()
