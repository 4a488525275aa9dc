"""The held-out loss of a sweep's skills, split into the steps where the person pushes and where they let go.

    python scripts/loss_split.py "sweep_dirs=[outputs/reproduce/full/5.1/sweep_k_default,outputs/reproduce/full/5.1/sweep_features_default]"

The simulated people let go of the device now and then, and the recorded wrench is then exactly zero (about an
eighth of the held-out steps). A mixture scores those labels near its σ floor, tens of nats below a pushing
step, so the training curves' mean over all steps (Fig. 5.4-5.6) mixes two quantities (skill_model/loss_split.py).
This scores every model of each sweep on the same held-out steps and reports the two kinds apart. Writes into the
Hydra run folder: loss_split.csv (per model and seed: the loss over all steps, over the pushing ones and over the
let-go ones; means over held-out demos), loss_split.png and results.json.
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv, write_json
from assembly_common.warp_runtime import init_warp
from skill_model.loss_split import KINDS, score_sweep


def _plot(rows: list[list], summaries: dict, path: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(2, len(summaries), figsize=(3.6 * len(summaries) + 0.6, 6.0), squeeze=False)
    for col, (sweep, summary) in enumerate(summaries.items()):
        models = summary["models"]
        names = list(models)
        # an MSE head's loss is a squared error, not a likelihood: shown, but not joined to the mixtures' line
        ticks = [n.split("_", 1)[-1] + (" (SE)" if models[n]["head"] != "mdn" else "") for n in names]
        for row, (kind, label) in enumerate((("push_loss", "pushing steps"), ("let_go_loss", "let-go steps (f_h = 0)"))):
            ax = axes[row, col]
            index = 4 + KINDS.index(kind)
            for i, name in enumerate(names):
                seeds = [r[index] for r in rows if r[0] == sweep and r[1] == name]
                ax.plot([i] * len(seeds), seeds, "o" if models[name]["head"] == "mdn" else "s", color="C0", alpha=0.45, ms=4)
            mdn = [i for i, n in enumerate(names) if models[n]["head"] == "mdn"]
            ax.plot(mdn, [models[names[i]][kind] for i in mdn], "-", color="C0")
            ax.set_xticks(range(len(names)), ticks, rotation=30, fontsize=7)
            if col == 0:
                ax.set_ylabel(f"held-out loss, {label}", fontsize=8)
            if row == 0:
                ax.set_title(f"{sweep} ({summary['let_go_share']:.1%} of steps let go)", fontsize=8)
    fig.suptitle("held-out loss on the same steps, pushing vs let go (dots: seeds; line: mean of the mixtures)",
                 fontsize=9)
    return save_figure(fig, path)


@hydra.main(config_path="../configs", config_name="loss_split", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    torch.set_num_threads(int(cfg.threads))
    out = Path(HydraConfig.get().runtime.output_dir)
    if not (OmegaConf.is_list(cfg.sweep_dirs) and cfg.sweep_dirs):
        raise ValueError(f"sweep_dirs must be a non-empty list of sweep folders, e.g. [outputs/sweep_k]; "
                         f"got {cfg.sweep_dirs}")
    if int(cfg.step) < 1:
        raise ValueError(f"step must be >= 1 recorded steps; got {cfg.step}")
    rows, summaries = [], {}
    for sweep in (Path(to_absolute_path(str(s))) for s in cfg.sweep_dirs):
        if sweep.name in summaries:
            raise ValueError(f"two sweeps are named {sweep.name}; their rows would mix")
        sweep_rows, summaries[sweep.name] = score_sweep(sweep, int(cfg.step), str(cfg.device))
        rows += sweep_rows
    write_csv(out / "loss_split.csv", ["sweep", "model", "seed", "head", *KINDS], rows)
    _plot(rows, summaries, out / "loss_split.png")
    write_json(out / "results.json", {"step": int(cfg.step), "sweeps": summaries})
    print(json.dumps({s: round(v["let_go_share"], 4) for s, v in summaries.items()}))


if __name__ == "__main__":
    main()
