"""Fig. 5.15: interpolation to the four corners of a square, FD vs JT in the motion-tracking FDCC (eq. 4.9).

Each corner is a fixed target for ``steps_per_corner`` controller steps of ``iterations`` internal
iterations; the end-effector path (FK of the commands) shows goal-directed FD vs distorted JT paths.
Writes results.json (path deviation from the straight corner-to-corner lines), paths.csv, fig5_15.png.

    python scripts/exp_fig5_15_waypoints.py [steps_per_corner=200] [smoke=true]
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="control/fig5_15", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    from fdcc_batched.experiments.waypoints import WaypointsConfig, run
    from fdcc_batched.studies.common import make_config

    config = make_config(WaypointsConfig, OmegaConf.to_container(cfg, resolve=True))
    results = run(config, HydraConfig.get().runtime.output_dir)
    print({k: v for k, v in results.items() if k in config.mappings})


if __name__ == "__main__":
    main()
