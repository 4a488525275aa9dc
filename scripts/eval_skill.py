"""Evaluate a trained skill in closed loop in the batched simulator (thesis section 5.1.2).

    python scripts/eval_skill.py outputs/train_skill/.../checkpoint.pt [eval.rollouts=1000] [eval.starts=fixed]

Writes results.json (summary per time limit), rollouts.csv (one row per rollout), boxplot.png (final goal
distance, Fig. 5.4-5.7 bottom), distance.png (goal distance over time, Fig. 5.3) and rollouts.rrd into the
Hydra run folder. The last stdout line is one JSON object with task, rollouts, success_rate,
median_time_s and wall_s (for the longest time limit).

Sweeps (configs/sweep/) set ``train_first=true``: the run trains (:func:`skill_model.jobs.train_job`, as scripts/train_skill.py) into its
own folder first (resuming if a checkpoint is there; ``train_results.json``), then evaluates that checkpoint;
results.json, written last, marks the model evaluated (``skip_done=true`` then runs nothing).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from assembly_common.results import is_evaluated, write_json
from assembly_common.warp_runtime import init_warp
from skill_model.jobs import eval_job, rewrite_positional


@hydra.main(config_path="../configs", config_name="eval_skill", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    if cfg.skip_done and is_evaluated(out_dir):  # results.json is written last, atomically
        print(json.dumps(json.loads((out_dir / "results.json").read_text())))
        return
    results = eval_job(cfg, out_dir)
    write_json(out_dir / "results.json", results)
    print(json.dumps(results))


if __name__ == "__main__":
    sys.argv = rewrite_positional(sys.argv)
    main()
