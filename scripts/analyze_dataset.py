"""Plots and a summary of a demonstration dataset (thesis Fig. 3.8a, 3.9-3.12, 5.1, 5.2).

    python scripts/analyze_dataset.py data/demos.hdf5 [mask=train] [max_distance=0.04]

Writes into the Hydra run folder: xyz_traces.png, f_h_band.png, f_h_variance.png, histograms.png,
features_over_time.png, durations.png, durations_by_order.png, force_modes.png (from how many situations
neighbouring demonstrations push in two separated ways) and results.json
(:func:`warp_assembly.demos.plots.dataset_report`).
"""

import json
import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig

from assembly_common.results import write_json
from assembly_common.warp_runtime import init_warp
from warp_assembly.demos.dataset import load_demos
from warp_assembly.demos.plots import dataset_report


@hydra.main(config_path="../configs", config_name="analyze_dataset", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    out = Path(HydraConfig.get().runtime.output_dir)
    path = Path(to_absolute_path(cfg.dataset))
    ds = load_demos(path, mask=cfg.mask)
    results = dataset_report(ds, out, max_distance=cfg.max_distance, band_bins=cfg.band_bins,
                             variance_bins=cfg.variance_bins, value_bins=cfg.value_bins,
                             overlay_demo=cfg.overlay_demo, same_start=cfg.same_start, max_traces=cfg.max_traces,
                             trend_window=cfg.trend_window, modes_queries=cfg.modes_queries,
                             modes_neighbours=cfg.modes_neighbours)
    results.update({"dataset": os.fspath(path), "mask": cfg.mask, "dataset_size_mb": path.stat().st_size / 2**20})
    write_json(out / "results.json", results)
    print(json.dumps({k: results[k] for k in ("demos", "duration_quartiles_s", "dataset_size_mb")}))


def _positional_dataset(argv: list[str]) -> list[str]:
    """Let ``analyze_dataset.py DATASET`` stand for ``dataset=DATASET``."""
    if len(argv) > 1 and "=" not in argv[1] and not argv[1].startswith("-"):
        return [argv[0], f"dataset={argv[1]}", *argv[2:]]
    return argv


if __name__ == "__main__":
    sys.argv = _positional_dataset(sys.argv)
    main()
