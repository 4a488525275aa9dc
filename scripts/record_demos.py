"""Record a dataset with the human-like scripted demonstrators (thesis section 3.2.4, 5.1.1).

    python scripts/record_demos.py                                   # 64 toy-brick demos
    python scripts/record_demos.py num_demos=1000 num_worlds=512 dataset=data/toy_1000.hdf5
    python scripts/record_demos.py task=peg_in_hole operator=hasty

Successful demonstrations are appended to ``dataset`` (robomimic-layout HDF5, atomic writes) as they come; a
relaunch of the same session (killed, or finished) stores only the demos still missing
(``warp_assembly.demos.resume``), and a dataset holding demos of the same seed from other settings is refused.
The run folder gets results.json (demos/min, success ratio of trials, duration quartiles, dataset size).
"""

import json
import os
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from assembly_common.atomic_io import atomic_write_text  # noqa: E402
from assembly_common.warp_runtime import init_warp
from warp_assembly.demos import DemonstratorConfig, OperatorFamily, RecordConfig, record_demos
from warp_assembly.demos.dataset import load_demos, make_env_args, write_demos
from warp_assembly.demos.resume import skip_stored, stored_session
from warp_assembly.tasks.library import make_task


@hydra.main(config_path="../configs", config_name="record_demos", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    out = Path(HydraConfig.get().runtime.output_dir)
    torch.set_num_threads(int(cfg.torch_threads))
    # the task group (configs/task/) gives name and kwargs; task_kwargs adds or overrides some
    kwargs = {**OmegaConf.to_container(cfg.task.kwargs, resolve=True), **OmegaConf.to_container(cfg.task_kwargs)}
    task = make_task(cfg.task.name, **kwargs)
    rec = RecordConfig(
        num_demos=cfg.num_demos, num_worlds=cfg.num_worlds, num_operators=cfg.num_operators,
        max_duration_s=cfg.max_duration_s, settle_frames=cfg.settle_frames, seed=cfg.seed, drain=bool(cfg.drain),
        session_experience=bool(cfg.session_experience), progress=bool(cfg.progress),
        family=OperatorFamily(**OmegaConf.to_container(cfg.operator)),
        demonstrator=DemonstratorConfig(**OmegaConf.to_container(cfg.demonstrator)),
    )  # fmt: skip
    dataset = Path(to_absolute_path(cfg.dataset))
    env_args = make_env_args(task.name, task.sim_params.to_dict())
    pending: list = []

    def flush() -> None:
        if pending:
            write_demos(dataset, pending, env_args, append=True, valid_fraction=cfg.valid_fraction, seed=cfg.seed)
            pending.clear()

    def on_demos(new: list) -> None:
        pending.extend(new)
        if len(pending) >= cfg.write_every:
            flush()

    # a relaunch (after a kill, or of a finished session) re-records its session and stores only what is missing
    stored = stored_session(dataset, task.name, rec.session_key(task), rec.seed, rec.num_demos)
    if stored:
        print(f"{dataset}: {len(stored)} of this session's {rec.num_demos} demos stored already; recording the "
              "session again from its seed, storing the rest")
    _, stats = record_demos(task, rec, device=cfg.device, on_demos=skip_stored(stored, on_demos))
    flush()
    stored = load_demos(dataset)
    results = {
        "task": task.name, "dataset": os.fspath(dataset), "dataset_bytes": dataset.stat().st_size,
        "dataset_demos": len(stored), "dataset_hours": float(stored.durations().sum() / 3600.0),
        "operator_family": OmegaConf.to_container(cfg.operator), **stats.summary(),
    }  # fmt: skip
    atomic_write_text(out / "results.json", json.dumps(results, indent=2))
    print(json.dumps({k: results[k] for k in ("dataset", "demos", "demos_per_min", "success_ratio", "duration_quartiles_s")}))


if __name__ == "__main__":
    main()
