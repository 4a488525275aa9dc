"""Record demonstrations by teleoperating the simulator with a SpaceMouse or the keyboard (section 3.2.3).

    python scripts/teleoperate.py input=spacemouse n_demos=20 dataset=data/my_demos.hdf5

Each successful demonstration is appended to ``dataset`` at once; the run folder gets results.json
(one line per attempt) and teleop.rrd.
"""

import json
import os
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from warp_assembly.demos.dataset import make_env_args
from warp_assembly.demos.teach_device import KeyboardDevice, SpaceMouseDevice, TeachDeviceModel
from warp_assembly.demos.teleop import RerunViewer, SessionConfig, run_session, task_scene_logger
from warp_assembly.sim import AssemblySim
from warp_assembly.tasks.library import make_task


@hydra.main(config_path="../configs", config_name="teleop", version_base=None)
def main(cfg: DictConfig) -> None:
    out = Path(HydraConfig.get().runtime.output_dir)
    # the task group (configs/task/) gives name and kwargs; task_kwargs adds or overrides some
    kwargs = {**OmegaConf.to_container(cfg.task.kwargs, resolve=True), **OmegaConf.to_container(cfg.task_kwargs)}
    task = make_task(cfg.task.name, **kwargs)
    sim = AssemblySim(task, 1, task.sim_params, device=cfg.device)
    td = cfg.teach_device
    model = TeachDeviceModel.from_bounds(
        task.force_limit if td.force_max is None else td.force_max,
        task.torque_limit if td.torque_max is None else td.torque_max,
        gain=td.gain, axis_signs=list(td.axis_signs), deadband=td.deadband, device=sim.device,
    )  # fmt: skip
    if cfg.input not in ("spacemouse", "keyboard"):
        raise ValueError(f"input must be 'spacemouse' or 'keyboard', got {cfg.input!r}")
    device = SpaceMouseDevice() if cfg.input == "spacemouse" else KeyboardDevice(step=td.keyboard_step)
    viewer = RerunViewer(
        spawn=cfg.viewer.spawn, save_path=out / "teleop.rrd" if cfg.viewer.save_rrd else None, log_scene=task_scene_logger(task)
    )
    session = SessionConfig(seed=cfg.seed, **OmegaConf.to_container(cfg.session))
    dataset = Path(to_absolute_path(cfg.dataset))
    try:
        outcomes = run_session(
            sim, task, model, device, dataset, make_env_args(task.name, task.sim_params.to_dict()),
            n_demos=cfg.n_demos, cfg=session, viewer=viewer,
        )  # fmt: skip
    finally:
        device.close()
    results = {
        "dataset": os.fspath(dataset),
        "kept": sum(o.kept for o in outcomes),
        "attempts": [{"reason": o.reason, "frames": o.frames} for o in outcomes],
    }
    (out / "results.json").write_text(json.dumps(results, indent=2))
    print(json.dumps({k: results[k] for k in ("dataset", "kept")}))


if __name__ == "__main__":
    main()
