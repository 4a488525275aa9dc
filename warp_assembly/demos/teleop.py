"""Interactive recording of demonstrations with a teach device (thesis section 3.2.3, Fig. 3.6).

A person steers the active part of one simulated world with an input device while watching it live
(the Rerun viewer); each frame ``(x_t, x_dot_t, f_h_t)`` is recorded at the simulator's frame rate.
A demonstration that reaches the goal is appended to the dataset at once (so a crash loses at most
the demonstration in progress); aborted, timed-out or failed ones are discarded, as in the thesis.

The simulator is anything with the :class:`AssemblySim` interface of ``warp_assembly.sim``::

    sim.reset(start_poses)   # (B, 7) torch float32 pose of A in O; may return the initial state
    state = sim.step(f_h)    # (B, 6) [N, N m] in A_o, one frame; state.x (B, 7), state.x_dot (B, 6),
                             # state.status (B,) int32 (0 = ok), state.time [s]
    sim.success() -> (B,) bool
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch
from tqdm import tqdm

from warp_assembly.demos.dataset import Demo, write_demos
from warp_assembly.demos.teach_device import InputDevice, TeachDeviceModel


@dataclass
class SessionConfig:
    """Settings of a teleoperation session.

    Attributes:
        max_duration_s: a demonstration still running after this long is discarded [s].
        realtime: pace frames to wall-clock time (off for scripted devices and tests).
        frame_dt: wall-clock period of one simulator frame when ``realtime`` [s].
        wait_for_motion: start recording only once the device leaves rest, so a person's reaction
            time at the start does not count as demonstration.
        seed: seeds the start-pose generator; stored in every demonstration.
        valid_fraction: share of demonstrations in ``mask/valid``.
        view_every: log every n-th frame to the viewer.
    """

    max_duration_s: float = 120.0
    realtime: bool = True
    frame_dt: float = 0.01
    wait_for_motion: bool = True
    seed: int = 0
    valid_fraction: float = 0.1
    view_every: int = 2


@dataclass
class DemoOutcome:
    """How one attempt ended: ``reason`` is success, aborted, timeout, sim_error or quit."""

    reason: str
    demo: Demo | None
    frames: int

    @property
    def kept(self) -> bool:
        return self.reason == "success"


class Viewer(Protocol):
    """Live view of the demonstration in progress."""

    def start_demo(self, index: int, start_pose: np.ndarray) -> None: ...

    def log_frame(self, t: float, x: np.ndarray, f_h: np.ndarray, goal_distance: float) -> None: ...

    def end_demo(self, outcome: DemoOutcome) -> None: ...


class RerunViewer:
    """Shows the active part's frame A, its trail, ``f_h`` and the goal distance in the Rerun viewer.

    Args:
        spawn: start a viewer window (else only ``save_path``, if given, receives the stream).
        save_path: also write an ``.rrd`` recording there.
        log_scene: called once with the recording stream to log the task's static geometry.
        force_scale: arrow length per newton of ``f_h`` [m/N].
    """

    def __init__(
        self,
        *,
        spawn: bool = True,
        save_path: str | os.PathLike | None = None,
        log_scene: Callable[[Any], None] | None = None,
        force_scale: float = 1e-3,
    ):
        import rerun as rr

        self._rr = rr
        self.rec = rr.RecordingStream("warp_assembly_teleop")
        if save_path is not None:
            self.rec.save(os.fspath(save_path))
        if spawn:
            self.rec.spawn()
        self._force_scale = force_scale
        self._trail: list[np.ndarray] = []
        self.rec.log("world/O", rr.TransformAxes3D(0.02), static=True)
        if log_scene is not None:
            log_scene(self.rec)

    def start_demo(self, index: int, start_pose: np.ndarray) -> None:
        self._trail = []
        self.rec.set_time("demo", sequence=index)
        self.rec.log("status", self._rr.TextLog(f"demonstration {index}: start {np.round(start_pose, 4).tolist()}"))

    def log_frame(self, t: float, x: np.ndarray, f_h: np.ndarray, goal_distance: float) -> None:
        rr = self._rr
        self.rec.set_time("sim_time", duration=t)
        quat_xyzw = [x[4], x[5], x[6], x[3]]  # the dataset's [qw, qx, qy, qz] -> Rerun's xyzw
        self.rec.log("world/A", rr.Transform3D(translation=x[:3], quaternion=rr.Quaternion(xyzw=quat_xyzw)))
        self.rec.log("world/A", rr.TransformAxes3D(0.01))
        self._trail.append(np.asarray(x[:3], dtype=np.float32))
        self.rec.log("world/trail", rr.LineStrips3D([np.stack(self._trail)]))
        self.rec.log("world/f_h", rr.Arrows3D(origins=[x[:3]], vectors=[np.asarray(f_h[:3]) * self._force_scale]))
        self.rec.log("plots/goal_distance", rr.Scalars(goal_distance))
        self.rec.log("plots/f_h", rr.Scalars(np.asarray(f_h, dtype=np.float64)))

    def end_demo(self, outcome: DemoOutcome) -> None:
        self.rec.log("status", self._rr.TextLog(f"{outcome.reason} after {outcome.frames} frames"))
        self.rec.flush()


def task_scene_logger(task: Any) -> Callable[[Any], None]:
    """Logs a task's passive part in O and its active part under A, from their ``.mesh`` (trimesh)."""

    def log(rec: Any) -> None:
        import rerun as rr

        for path, part, color in (("world/passive", task.passive, (150, 150, 160)), ("world/A/active", task.active, (230, 140, 40))):
            mesh = part.mesh
            rec.log(path, rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.faces, albedo_factor=color), static=True)

    return log


def record_demo(
    sim: Any,
    model: TeachDeviceModel,
    device: InputDevice,
    start_pose: torch.Tensor,
    *,
    task_name: str,
    cfg: SessionConfig,
    meta: dict | None = None,
    viewer: Viewer | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> DemoOutcome:
    """Run one teleoperated attempt from ``start_pose`` ``(7,)`` in world 0 of ``sim``.

    Frame ``k`` records the state ``x_k``, ``x_dot_k`` and the wrench ``f_h_k`` applied during the
    step after it; the final frame is the state that reached the goal, with ``f_h = 0``.

    Returns:
        The outcome; on success ``demo`` holds ``T`` frames and metadata (``meta`` merged in).
    """
    sim_device = model.stiffness.device
    start = torch.as_tensor(start_pose, dtype=torch.float32, device=sim_device).reshape(1, 7)
    initial = sim.reset(start)
    time0 = float(getattr(initial, "time", 0.0))
    x0 = start[0].cpu().numpy() if initial is None else _world0(initial.x)
    xd0 = np.zeros(6) if initial is None else _world0(initial.x_dot)
    xs, xds, ts, fs = [x0], [xd0], [0.0], []
    if viewer is not None:
        viewer.start_demo(int((meta or {}).get("session_trial", 0)), x0)
    pace = _Pacer(cfg, clock, sleep)

    reading = device.read()
    while cfg.wait_for_motion and not bool(model(reading.displacement).abs().gt(0).any()):
        if reading.events & {"quit"}:
            return _finish(viewer, DemoOutcome("quit", None, 0))
        pace.wait()
        reading = device.read()

    outcome = ""
    while not outcome:
        if reading.events & {"quit"}:
            outcome = "quit"
            break
        if "abort" in reading.events:
            outcome = "aborted"
            break
        f_h = model(torch.as_tensor(reading.displacement).reshape(1, 6))
        state = sim.step(f_h)
        fs.append(f_h[0].cpu().numpy())
        if int(state.status[0]) != 0:
            outcome = "sim_error"
            break
        xs.append(_world0(state.x))
        xds.append(_world0(state.x_dot))
        ts.append(float(state.time) - time0)
        if viewer is not None and len(fs) % cfg.view_every == 0:
            viewer.log_frame(ts[-1], xs[-1], fs[-1], float(np.linalg.norm(xs[-1][:3])))
        if bool(sim.success()[0]):
            outcome = "success"
        elif ts[-1] >= cfg.max_duration_s - 1e-9:  # summed float frame times fall just short
            outcome = "timeout"
        else:
            pace.wait()
            reading = device.read()

    if outcome != "success":
        return _finish(viewer, DemoOutcome(outcome, None, len(fs)))
    fs.append(np.zeros(6))
    demo = Demo(
        x=np.stack(xs),
        x_dot=np.stack(xds),
        f_h=np.stack(fs),
        t=np.asarray(ts, dtype=np.float64),
        meta={"task": task_name, "start_pose": x0, "seed": cfg.seed, "success": True, **(meta or {})},
    )
    return _finish(viewer, DemoOutcome("success", demo, len(fs) - 1))


def run_session(
    sim: Any,
    task: Any,
    model: TeachDeviceModel,
    device: InputDevice,
    dataset_path: str | os.PathLike,
    env_args: dict,
    *,
    n_demos: int,
    cfg: SessionConfig,
    viewer: Viewer | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> list[DemoOutcome]:
    """Record until ``n_demos`` demonstrations succeeded or the operator quits.

    Start poses come from ``task.sample_start_poses(1, generator)`` with a generator seeded by
    ``cfg.seed``; every successful demonstration is appended to ``dataset_path`` right away.

    Returns:
        Every attempt's outcome, in order.
    """
    if n_demos < 1:
        raise ValueError(f"n_demos must be >= 1, got {n_demos}")
    generator = torch.Generator().manual_seed(cfg.seed)
    operator = {"kind": "human", "device": device.name, "teach_device": model.to_dict()}
    outcomes: list[DemoOutcome] = []
    progress = tqdm(total=n_demos, desc="demonstrations", unit="demo")
    try:
        while progress.n < n_demos:
            start = task.sample_start_poses(1, generator)[0]
            meta = {"operator": operator, "sim_params": env_args["env_kwargs"], "session_trial": len(outcomes)}
            outcome = record_demo(
                sim, model, device, start, task_name=task.name, cfg=cfg, meta=meta, viewer=viewer, clock=clock, sleep=sleep
            )
            outcomes.append(outcome)
            if outcome.kept:
                write_demos(dataset_path, [outcome.demo], env_args, valid_fraction=cfg.valid_fraction, seed=cfg.seed)
                progress.update(1)
            progress.set_postfix(last=outcome.reason, tried=len(outcomes))
            if outcome.reason == "quit":
                break
    finally:
        progress.close()
    return outcomes


class _Pacer:
    """Sleeps to the next frame deadline; never tries to catch up on frames already late."""

    def __init__(self, cfg: SessionConfig, clock: Callable[[], float], sleep: Callable[[float], None]):
        self._on, self._dt, self._clock, self._sleep = cfg.realtime, cfg.frame_dt, clock, sleep
        self._next = clock()

    def wait(self) -> None:
        if not self._on:
            return
        self._next += self._dt
        delay = self._next - self._clock()
        if delay > 0:
            self._sleep(delay)
        elif -delay > self._dt:
            self._next = self._clock()


def _world0(t: torch.Tensor) -> np.ndarray:
    return t[0].detach().cpu().numpy().astype(np.float64)


def _finish(viewer: Viewer | None, outcome: DemoOutcome) -> DemoOutcome:
    if viewer is not None:
        viewer.end_demo(outcome)
    return outcome

