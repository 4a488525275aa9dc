"""Record demonstrations by teleoperating the simulator with a SpaceMouse or the keyboard (section 3.2.3).

    python scripts/teleoperate.py input=spacemouse n_demos=20 dataset=data/my_demos.hdf5

Each successful demonstration is appended to ``dataset`` at once; the run folder gets results.json
(every attempt's outcome, written when the session ends) and teleop.rrd (the whole session, whatever
the live view). The terminal shows the device's key map, where the live view is (``viewer.mode``:
auto, native, web, none) and a live status line; stdout gets one JSON line at the end.
"""

import json
import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from assembly_common.warp_runtime import init_warp
from warp_assembly.demos.dataset import make_env_args
from warp_assembly.demos.teach_device import KeyboardDevice, SpaceMouseDevice, TeachDeviceModel, controls_help
from warp_assembly.demos.teleop import RerunViewer, SessionConfig, TerminalStatus, run_session, task_scene_logger
from warp_assembly.sim import AssemblySim
from warp_assembly.tasks.library import make_task


@hydra.main(config_path="../configs", config_name="teleop", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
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
    v = cfg.viewer
    viewer = RerunViewer(
        mode=v.mode, save_path=out / "teleop.rrd", log_scene=task_scene_logger(task),
        bind_ip=v.bind_ip, web_port=v.web_port, grpc_port=v.grpc_port,
    )  # fmt: skip
    session = SessionConfig(seed=cfg.seed, **OmegaConf.to_container(cfg.session))
    dataset = Path(to_absolute_path(cfg.dataset))
    # opened last: it puts the terminal in cbreak mode, which close() must undo whatever happens after
    device = SpaceMouseDevice() if cfg.input == "spacemouse" else KeyboardDevice(step=td.keyboard_step)
    status = TerminalStatus(cfg.n_demos)
    start = "recording starts when the device leaves rest" if session.wait_for_motion else "recording starts at once"
    print(
        f"{controls_help(device, model)}\n{viewer.live.describe()}\n"
        f"dataset: {dataset} (each kept demonstration is appended at once); {start}; "
        f"an attempt is discarded after {session.max_duration_s:g} s",
        file=sys.stderr, flush=True,
    )  # fmt: skip
    try:
        outcomes = run_session(
            sim, task, model, device, dataset, make_env_args(task.name, task.sim_params.to_dict()),
            n_demos=cfg.n_demos, cfg=session, viewer=[status, viewer],
        )  # fmt: skip
    finally:
        device.close()
        viewer.close()
    results = {
        "dataset": os.fspath(dataset),
        "kept": sum(o.kept for o in outcomes),
        "tried": sum(o.started for o in outcomes),
        "viewer": {"mode": viewer.live.mode, "url": viewer.live.url, "notes": list(viewer.live.notes)},
        "recording": os.fspath(out / "teleop.rrd"),
        "attempts": [{"reason": o.reason, "frames": o.frames} for o in outcomes],
    }
    (out / "results.json").write_text(json.dumps(results, indent=2))
    print(json.dumps({k: results[k] for k in ("dataset", "kept", "tried")}))


if __name__ == "__main__":
    main()
