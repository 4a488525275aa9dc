"""Skill controllers on simulated arms (thesis sections 3.4, 5.3): a trained skill drives batched FDCC arms
that hold the active part.

    python scripts/eval_skill_controller.py                      # shipped toy-brick skill, 16 UR10e arms
    python scripts/eval_skill_controller.py CHECKPOINT trials=1000 time_limit=60
    python scripts/eval_skill_controller.py task=satellite_cube trials=1000 time_limit=60

Writes results.json, trials.csv, traces.png (Fig. 5.22 / 5.24: commanded wrench and relative pose),
distance.png (goal distance, free part in grey), offset.png (success against the start offset) and
cells.rrd (arms, parts, force arrows) into the Hydra run folder. The last stdout line is one JSON object
{"task", "robot", "trials", "success_rate", "median_time_s", "free_part_success_rate", "wall_s", ...}.
The job itself is :func:`skill_controller.jobs.eval_job`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from assembly_common.results import write_json
from assembly_common.warp_runtime import init_warp
from skill_controller.jobs import eval_job
from skill_model.jobs import rewrite_positional


@hydra.main(config_path="../configs", config_name="eval_skill_controller", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    out = Path(HydraConfig.get().runtime.output_dir)
    results = eval_job(cfg, out)
    write_json(out / "results.json", results)
    free_rate = results["free_part_success_rate"]
    print(f"{results['task']} on {results['trials']} {results['robot']} arms: {100 * results['success_rate']:.1f} % "
          f"assembled within {results['time_limit_s']:g} s (free part: "
          f"{'-' if free_rate is None else f'{100 * free_rate:.1f} %'}), median {results['median_time_s']} s; "
          f"results in {out}")
    print(json.dumps({k: results[k] for k in ("task", "robot", "trials", "success_rate", "median_time_s",
                                              "free_part_success_rate", "wall_s", "arm_cycles_per_s")}))


if __name__ == "__main__":
    sys.argv = rewrite_positional(sys.argv)
    main()
