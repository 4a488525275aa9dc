"""Interactive recording of demonstrations with a teach device (thesis section 3.2.3, Fig. 3.6).

A person steers the active part of one simulated world with an input device while watching it live;
each frame ``(x_t, x_dot_t, f_h_t)`` is recorded at the simulator's frame rate. A demonstration that
reaches the goal is appended to the dataset at once (so a crash loses at most the demonstration in
progress); aborted, timed-out or failed ones are discarded, as in the thesis.

Watchers (the :class:`Viewer` protocol): :class:`TerminalStatus` (the terminal's live status line and a
line per attempt) and :class:`RerunViewer` (Rerun: a native window, the web viewer or only an ``.rrd``
file, whichever this machine allows); :class:`ViewerGroup` drops one that fails, so no viewer can end
a session or lose a demonstration.

The simulator is anything with the :class:`AssemblySim` interface of ``warp_assembly.sim``::

    sim.reset(start_poses)   # (B, 7) torch float32 pose of A in O; may return the initial state
    state = sim.step(f_h)    # (B, 6) [N, N m] in A_o, one frame; state.x (B, 7), state.x_dot (B, 6),
                             # state.status (B,) int32 (0 = ok), state.time [s]
    sim.success() -> (B,) bool
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import IO, Any, Protocol

import numpy as np
import torch

from warp_assembly.demos.dataset import Demo, write_demos
from warp_assembly.demos.teach_device import InputDevice, TeachDeviceModel
from warp_assembly.viz.live_view import DisplayProbe, close_live_view, open_live_view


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
        """The attempt reached the goal (its demonstration goes to the dataset)."""
        return self.reason == "success"

    @property
    def started(self) -> bool:
        """Recording began: every attempt but quitting while the device still rested."""
        return self.frames > 0 or self.reason != "quit"


class Viewer(Protocol):
    """Live view of the demonstration in progress."""

    def start_demo(self, index: int, start_pose: np.ndarray) -> None: ...

    def log_frame(self, t: float, x: np.ndarray, f_h: np.ndarray, goal_distance: float) -> None: ...

    def end_demo(self, outcome: DemoOutcome) -> None: ...


TRAIL_PIECE = 100  # trail points per logged piece (RerunViewer)


class RerunViewer:
    """Shows the active part's frame A, its trail, ``f_h`` and the goal distance in Rerun.

    Every message also goes to ``save_path`` (an ``.rrd`` file), so nothing depends on a live viewer:
    where the live view goes is :func:`warp_assembly.viz.live_view.open_live_view`'s choice
    (``mode``: auto, native, web, none), and ``live`` says what it got.

    Args:
        mode: the live view, one of ``warp_assembly.viz.live_view.VIEWER_MODES``.
        save_path: write an ``.rrd`` recording there (required when ``mode="none"``).
        log_scene: called once with the recording stream to log the task's static geometry.
        force_scale: arrow length per newton of ``f_h`` [m/N].
        bind_ip, web_port, grpc_port, probe: where the web viewer serves, and what the machine can
            show, as in ``open_live_view``.
    """

    def __init__(
        self,
        *,
        mode: str = "auto",
        save_path: str | os.PathLike | None = None,
        log_scene: Callable[[Any], None] | None = None,
        force_scale: float = 1e-3,
        bind_ip: str = "127.0.0.1",
        web_port: int = 9090,
        grpc_port: int = 9876,
        probe: DisplayProbe | None = None,
    ):
        import rerun as rr

        self._rr = rr
        self.rec = rr.RecordingStream("warp_assembly_teleop")
        self.live = open_live_view(
            self.rec, mode, save_path, bind_ip=bind_ip, web_port=web_port, grpc_port=grpc_port, probe=probe
        )
        self._force_scale = force_scale
        self._piece: list[np.ndarray] = []  # the newest piece of the trail
        self._points = 0  # trail points of this attempt
        self.rec.log("world/O", rr.TransformAxes3D(0.02), static=True)
        self.rec.log("world/A", rr.TransformAxes3D(0.01), static=True)
        if log_scene is not None:
            log_scene(self.rec)

    def start_demo(self, index: int, start_pose: np.ndarray) -> None:
        self.rec.set_time("demo", sequence=index)
        for j in range(-(-self._points // TRAIL_PIECE)):  # the previous attempt's pieces
            self.rec.log(f"world/trail/{j}", self._rr.Clear(recursive=False))
        self._piece, self._points = [], 0
        self.rec.log("status", self._rr.TextLog(f"demonstration {index}: start {np.round(start_pose, 4).tolist()}"))

    def log_frame(self, t: float, x: np.ndarray, f_h: np.ndarray, goal_distance: float) -> None:
        rr = self._rr
        self.rec.set_time("sim_time", duration=t)
        quat_xyzw = [x[4], x[5], x[6], x[3]]  # the dataset's [qw, qx, qy, qz] -> Rerun's xyzw
        self.rec.log("world/A", rr.Transform3D(translation=x[:3], quaternion=rr.Quaternion(xyzw=quat_xyzw)))
        # the trail is logged in pieces of TRAIL_PIECE points, each frame re-logging only the newest:
        # one growing strip made every frame cost O(trail), 14 ms at 6000 points (2 min), past the frame budget
        point = np.asarray(x[:3], dtype=np.float32)
        if self._points and self._points % TRAIL_PIECE == 0:
            self._piece = self._piece[-1:]  # the new piece starts where the last one ended
        self._piece.append(point)
        self.rec.log(f"world/trail/{self._points // TRAIL_PIECE}", rr.LineStrips3D([np.stack(self._piece)]))
        self._points += 1
        self.rec.log("world/f_h", rr.Arrows3D(origins=[x[:3]], vectors=[np.asarray(f_h[:3]) * self._force_scale]))
        self.rec.log("plots/goal_distance", rr.Scalars(goal_distance))
        self.rec.log("plots/f_h", rr.Scalars(np.asarray(f_h, dtype=np.float64)))

    def end_demo(self, outcome: DemoOutcome) -> None:
        # no flush here: a flush waits for every sink, and a live viewer that is gone makes it wait
        # seconds and raise; the file sink writes in the background and close() flushes it
        self.rec.log("status", self._rr.TextLog(f"{outcome.reason} after {outcome.frames} frames"))

    def close(self) -> None:
        """Flush and close the recording (the ``.rrd`` file is complete afterwards); never raises."""
        close_live_view(self.rec)


class TerminalStatus:
    """The operator's terminal: a live one-line status while recording and a line per finished attempt.

    The live line (rewritten in place, at most every ``interval`` seconds of wall-clock time) shows the
    attempt, its elapsed simulated time, the goal distance, the commanded ``f_h`` and kept/tried; on a
    stream that is not a terminal (a log file) only the per-attempt lines are written.

    Counts: ``tried`` is the attempts whose recording began (quitting while the device rests is no
    attempt), ``kept`` those that reached the goal, of ``n_demos`` wanted.

    Args:
        n_demos: successful demonstrations wanted.
        stream: where to write (default ``sys.stderr``, so stdout stays for results).
        live: rewrite a status line in place; default: ``stream`` is a terminal.
        interval: shortest wall-clock time between two live updates [s].
        width: columns a line may use; default: the terminal's width.
        clock: wall-clock time [s], for the update interval.
    """

    def __init__(
        self,
        n_demos: int,
        stream: IO[str] | None = None,
        *,
        live: bool | None = None,
        interval: float = 0.1,
        width: int | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.stream = sys.stderr if stream is None else stream
        self.live = _isatty(self.stream) if live is None else live
        self.n_demos, self.interval, self._width, self._clock = n_demos, interval, width, clock
        self.kept = self.tried = 0
        self._index, self._t, self._last, self._dirty = 0, 0.0, -math.inf, False

    def start_demo(self, index: int, start_pose: np.ndarray) -> None:
        self._index, self._t = index, 0.0
        distance = float(np.linalg.norm(np.asarray(start_pose)[:3]))
        self._show(
            f"demo {index}: waiting - move the device to start recording ({distance * 1e3:.1f} mm from the goal)"
            f"   kept {self.kept}/{self.n_demos} tried {self.tried}",
        )

    def log_frame(self, t: float, x: np.ndarray, f_h: np.ndarray, goal_distance: float) -> None:
        self._t = t
        if self._clock() - self._last >= self.interval:
            self._show(status_line(self._index, t, goal_distance, f_h, self.kept, self.n_demos, self.tried))

    def end_demo(self, outcome: DemoOutcome) -> None:
        self.tried += outcome.started
        self.kept += outcome.kept
        what = {"success": "kept", "quit": "discarded, session ends" if outcome.started else "session ends"}.get(
            outcome.reason, "discarded"
        )
        self._clear()
        self.stream.write(
            f"demo {self._index}: {outcome.reason} after {outcome.frames} frames ({self._t:.2f} s), {what}"
            f"   kept {self.kept}/{self.n_demos} tried {self.tried}\n"
        )
        self.stream.flush()

    def _show(self, line: str) -> None:
        if not self.live:
            return
        width = self._width or _columns(self.stream)
        # a line longer than the terminal wraps, and "\r" would then rewrite only its last row
        self.stream.write("\r\x1b[K" + line[: max(width - 1, 20)])
        self.stream.flush()
        self._last, self._dirty = self._clock(), True

    def _clear(self) -> None:
        if self.live and self._dirty:
            self.stream.write("\r\x1b[K")
            self._dirty = False


def status_line(
    index: int, t: float, goal_distance: float, f_h: np.ndarray, kept: int, n_demos: int, tried: int
) -> str:
    """One live status line: attempt ``index``, elapsed ``t`` [s], ``goal_distance`` [m], ``f_h`` ``(6,)`` [N, N m]."""
    f = np.asarray(f_h, dtype=np.float64)
    force = " ".join(f"{v:+5.1f}" for v in f[:3])
    torque = " ".join(f"{v:+5.2f}" for v in f[3:])
    return (
        f"demo {index} {t:6.2f} s | goal {goal_distance * 1e3:6.1f} mm | f {force} N | tau {torque} N m"
        f" | kept {kept}/{n_demos} tried {tried}"
    )


class ViewerGroup:
    """Forwards each call to several viewers; one that raises is reported once and dropped.

    So a live view that breaks (a closed window, a lost connection) never ends the session nor
    loses the demonstration in progress: the others, and the dataset, carry on.

    Args:
        viewers: the viewers, called in order.
        warn: receives one message per dropped viewer (default: a line on stderr).
    """

    def __init__(self, viewers: Sequence[Viewer], warn: Callable[[str], None] | None = None):
        self.viewers = list(viewers)
        self._warn = warn or (lambda msg: print(msg, file=sys.stderr, flush=True))

    def start_demo(self, index: int, start_pose: np.ndarray) -> None:
        self._each("start_demo", index, start_pose)

    def log_frame(self, t: float, x: np.ndarray, f_h: np.ndarray, goal_distance: float) -> None:
        self._each("log_frame", t, x, f_h, goal_distance)

    def end_demo(self, outcome: DemoOutcome) -> None:
        self._each("end_demo", outcome)

    def _each(self, method: str, *args: Any) -> None:
        for viewer in list(self.viewers):
            try:
                getattr(viewer, method)(*args)
            except Exception as err:  # noqa: BLE001 -- whatever a viewer does wrong, recording goes on
                self.viewers.remove(viewer)
                self._warn(f"\nviewer {type(viewer).__name__} failed ({type(err).__name__}: {err}); recording goes on without it")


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
    viewer: Viewer | Sequence[Viewer] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> DemoOutcome:
    """Run one teleoperated attempt from ``start_pose`` ``(7,)`` in world 0 of ``sim``.

    Frame ``k`` records the state ``x_k``, ``x_dot_k`` and the wrench ``f_h_k`` applied during the
    step after it; the final frame is the state that reached the goal, with ``f_h = 0``. The device is
    returned to rest first (``device.rest()``), and ``viewer`` (one or several) is called through a
    :class:`ViewerGroup`, so a failing viewer is dropped instead of ending the attempt.

    Returns:
        The outcome; on success ``demo`` holds ``T`` frames and metadata (``meta`` merged in).
    """
    sim_device = model.stiffness.device
    viewer = _as_group(viewer)
    device.rest()
    start = torch.as_tensor(start_pose, dtype=torch.float32, device=sim_device).reshape(1, 7)
    initial = sim.reset(start)
    time0 = float(getattr(initial, "time", 0.0))
    x0 = start[0].cpu().numpy() if initial is None else _world0(initial.x)
    xd0 = np.zeros(6) if initial is None else _world0(initial.x_dot)
    xs, xds, ts, fs = [x0], [xd0], [0.0], []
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
        if len(fs) % cfg.view_every == 0:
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
    viewer: Viewer | Sequence[Viewer] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> list[DemoOutcome]:
    """Record until ``n_demos`` demonstrations succeeded or the operator quits.

    Start poses come from ``task.sample_start_poses(1, generator)`` with a generator seeded by
    ``cfg.seed``; every successful demonstration is appended to ``dataset_path`` right away.
    ``viewer``: what watches the attempts, e.g. a :class:`TerminalStatus` (the session's progress
    display) and a :class:`RerunViewer`; one that fails is dropped for the rest of the session.

    Returns:
        Every attempt's outcome, in order.
    """
    if n_demos < 1:
        raise ValueError(f"n_demos must be >= 1, got {n_demos}")
    generator = torch.Generator().manual_seed(cfg.seed)
    operator = {"kind": "human", "device": device.name, "teach_device": model.to_dict()}
    outcomes: list[DemoOutcome] = []
    viewer = _as_group(viewer)
    kept = 0
    while kept < n_demos:
        start = task.sample_start_poses(1, generator)[0]
        meta = {"operator": operator, "sim_params": env_args["env_kwargs"], "session_trial": len(outcomes),
                "action_scale": model.bound.cpu().numpy().astype(np.float64)}  # the device's bound, as recorded demos
        outcome = record_demo(
            sim, model, device, start, task_name=task.name, cfg=cfg, meta=meta, viewer=viewer, clock=clock, sleep=sleep
        )
        outcomes.append(outcome)
        if outcome.kept:
            write_demos(dataset_path, [outcome.demo], env_args, valid_fraction=cfg.valid_fraction, seed=cfg.seed)
            kept += 1
        if outcome.reason == "quit":
            break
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


def _finish(viewer: ViewerGroup, outcome: DemoOutcome) -> DemoOutcome:
    viewer.end_demo(outcome)
    return outcome


def _as_group(viewer: Viewer | Sequence[Viewer] | None) -> ViewerGroup:
    if isinstance(viewer, ViewerGroup):
        return viewer  # keep its record of dropped viewers across attempts
    if viewer is None:
        return ViewerGroup([])
    return ViewerGroup(list(viewer) if isinstance(viewer, (list, tuple)) else [viewer])


def _columns(stream: IO[str], fallback: int = 100) -> int:
    # the stream's own terminal: stdout may be redirected to a file while stderr is the terminal
    try:
        return os.get_terminal_size(stream.fileno()).columns or fallback
    except (AttributeError, ValueError, OSError):
        return fallback


def _isatty(stream: IO[str]) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # a closed or file-less stream
        return False

