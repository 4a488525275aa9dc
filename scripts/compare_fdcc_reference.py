"""FDCC next to cartesian_controllers: settling to static targets from random starts, one choice at a time.

Writes results.json (per robot and variant: settled fraction, settling time, final error, overshoot, peak joint
speed; medians with bootstrap 95 % intervals and 2.5 / 97.5 % percentiles), settling.csv and compare_reference.png.

    python scripts/compare_fdcc_reference.py [smoke=true]

Any field of configs/control/compare_reference.yaml can be overridden (robots, starts, joint_spread, variants, ...).
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp


@hydra.main(config_path="../configs", config_name="control/compare_reference", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    import torch

    from fdcc_batched.experiments.reference_comparison import ReferenceComparisonConfig, run
    from fdcc_batched.studies.common import make_config

    torch.set_num_threads(1)  # small batched ops: the thread pool's hand-off costs more than it gains here
    values = OmegaConf.to_container(cfg, resolve=True)
    values.pop("thesis", None)  # the YAML anchor the thesis variants merge in
    results = run(make_config(ReferenceComparisonConfig, values), HydraConfig.get().runtime.output_dir)
    for robot, entry in results["robots"].items():
        for name, v in entry["variants"].items():
            print(f"{robot:7s} {name:34s} settled {v['settled_fraction']:5.2f}  t_s median {v['settling_time_s']['median']}")


if __name__ == "__main__":
    main()
