"""Fig. 5.19: the KR16's end effector behaves like a spring-damper under a person's pushes (compliance control).

Writes results.json (steady displacement per push vs ``F / K``), compliance.csv and fig5_19.png.

    python scripts/exp_fig5_19_compliance.py [smoke=true]
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="control/fig5_19", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    from fdcc_batched.experiments.compliance import ComplianceConfig, run
    from fdcc_batched.studies.common import make_config

    config = make_config(ComplianceConfig, OmegaConf.to_container(cfg, resolve=True))
    results = run(config, HydraConfig.get().runtime.output_dir)
    print(results)


if __name__ == "__main__":
    main()
