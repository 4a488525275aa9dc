"""Fig. 5.16: tracking a target moving around a square at constant speed, ``K_P = k_p diag(1,1,1,.1,.1,.1)`` swept.

All gains run in one batch (one robot per ``k_p``). Writes results.json (RMS / max translational and
rotational tracking errors per ``k_p``), tracking.csv and fig5_16.png (paths on top, errors below).

    python scripts/exp_fig5_16_tracking.py [smoke=true]
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="control/fig5_16", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    from fdcc_batched.experiments.tracking import TrackingConfig, run
    from fdcc_batched.studies.common import make_config

    config = make_config(TrackingConfig, OmegaConf.to_container(cfg, resolve=True))
    results = run(config, HydraConfig.get().runtime.output_dir)
    print(results)


if __name__ == "__main__":
    main()
