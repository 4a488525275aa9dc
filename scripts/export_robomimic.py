"""A copy of a demonstration dataset that robomimic trains on as the skills do: at the skill's stride, with
normalised actions (warp_assembly.demos.dataset.export_robomimic, docs/datasets.md "Training with robomimic").

    python scripts/export_robomimic.py data/demos_toy_brick.hdf5                  # stride 10, normalised
    python scripts/export_robomimic.py data/demos.hdf5 stride=10 normalise=true all_phases=true
    python scripts/export_robomimic.py data/old.hdf5 "action_scale=[34,34,34,3.4,3.4,3.4]"   # a file without one

Writes the export atomically (default: ``<dataset>_robomimic_s<stride>.hdf5`` beside the dataset) and
results.json (its settings, demos, frames and action scale) into the Hydra run folder; the last stdout line is
that JSON object.
"""

import json
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from assembly_common.results import write_json
from warp_assembly.demos.dataset import export_robomimic


@hydra.main(config_path="../configs", config_name="export_robomimic", version_base=None)
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    source = Path(to_absolute_path(cfg.dataset))
    stride = int(cfg.stride)
    dest = Path(to_absolute_path(cfg.out)) if cfg.out else source.with_name(f"{source.stem}_robomimic_s{stride}.hdf5")
    scale = OmegaConf.to_container(cfg.action_scale) if cfg.action_scale is not None else None
    summary = export_robomimic(source, dest, stride, normalise=bool(cfg.normalise), all_phases=bool(cfg.all_phases),
                               action_scale=scale)
    write_json(run_dir / "results.json", summary)
    print(json.dumps(summary))


def _positional_dataset(argv: list[str]) -> list[str]:
    """Let ``export_robomimic.py DATASET`` stand for ``dataset=DATASET``."""
    if len(argv) > 1 and "=" not in argv[1] and not argv[1].startswith("-"):
        return [argv[0], f"dataset={argv[1]}", *argv[2:]]
    return argv


if __name__ == "__main__":
    sys.argv = _positional_dataset(sys.argv)
    main()
