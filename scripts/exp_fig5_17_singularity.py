"""Fig. 5.17: free force control (eq. 4.10, plus damping) of the LWA4P pulled to its workspace limit.

The same run for FDCC (``fd``) and admittance through the Jacobian inverse (``ji``) and DLS (``dls``).
Writes results.json (peak and peak-change of commanded joint velocities, reach), joints.csv, fig5_17.png.

    python scripts/exp_fig5_17_singularity.py [smoke=true]
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="control/fig5_17", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    from fdcc_batched.experiments.singularity import SingularityConfig, run
    from fdcc_batched.studies.common import make_config

    config = make_config(SingularityConfig, OmegaConf.to_container(cfg, resolve=True))
    results = run(config, HydraConfig.get().runtime.output_dir)
    print(results)


if __name__ == "__main__":
    main()
