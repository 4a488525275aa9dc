"""Log a batch of assembly worlds to a Rerun recording (``.rrd``) for replay.

Worlds are laid out side by side on a grid (spacing a few part sizes), each with its passive part
(static) and its active part moving over time; the goal distance of every world is a scalar plot.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from warp_assembly.tasks.base import AssemblyTask

PASSIVE_COLOR = (150, 150, 160, 255)
ACTIVE_COLOR = (230, 120, 40, 255)


def world_offsets(n: int, pitch: float) -> np.ndarray:
    """(n, 3) grid offsets (m) for n worlds, ``pitch`` apart in x and y."""
    cols = max(int(math.ceil(math.sqrt(n))), 1)
    i = np.arange(n)
    return np.stack([(i % cols) * pitch, (i // cols) * pitch, np.zeros(n)], 1)


def record_batch(
    path: str,
    task: AssemblyTask,
    x: np.ndarray,
    frame_dt: float,
    labels: list[str] | None = None,
    application_id: str = "warp_assembly",
) -> str:
    """Write ``x`` (T, W, 7) poses of W worlds over T frames (``frame_dt`` s apart) to ``path`` (.rrd).

    Returns the path. Headless: nothing is spawned (open it with ``rerun PATH`` or ``scripts/replay.py``).
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 3 or x.shape[2] != 7:
        raise ValueError(f"x must have shape (T, W, 7), got {x.shape}")
    T, W, _ = x.shape
    labels = labels or [f"world_{w}" for w in range(W)]
    if len(labels) != W:
        raise ValueError(f"need one label per world ({W}), got {len(labels)}")
    pitch = 3.0 * float(max(task.passive.mesh.extents.max(), task.active.mesh.extents.max()))
    offsets = world_offsets(W, pitch)
    rec = rr.RecordingStream(application_id)
    rec.save(path)
    pm, am = task.passive.mesh, task.active.mesh
    for w, name in enumerate(labels):
        base = f"worlds/{name}"
        rec.log(base, rr.Transform3D(translation=offsets[w]), static=True)
        rec.log(f"{base}/passive", rr.Mesh3D(vertex_positions=pm.vertices, triangle_indices=pm.faces,
                                            albedo_factor=PASSIVE_COLOR), static=True)
        rec.log(f"{base}/active/mesh", rr.Mesh3D(vertex_positions=am.vertices, triangle_indices=am.faces,
                                                albedo_factor=ACTIVE_COLOR), static=True)
    times = np.arange(T) * frame_dt
    dist = np.linalg.norm(x[:, :, :3], axis=2)
    for w, name in enumerate(labels):
        # columnar logging: one call per world and component instead of one per frame
        rec.send_columns(
            f"worlds/{name}/active",
            indexes=[rr.TimeColumn("sim_time", duration=times)],
            columns=rr.Transform3D.columns(translation=x[:, w, :3],
                                           quaternion=x[:, w, [4, 5, 6, 3]]),  # Rerun wants xyzw
        )
        rec.send_columns(
            f"goal_distance/{name}",
            indexes=[rr.TimeColumn("sim_time", duration=times)],
            columns=rr.Scalars.columns(scalars=dist[:, w]),
        )
    rec.flush()
    return path


def demos_to_rrd(dataset: str, out: str, demos: list[int] | None = None, first: int | None = None,
                 task_name: str | None = None, task_kwargs: dict | None = None) -> str:
    """Write demonstrations of an HDF5 ``dataset`` side by side to the recording ``out``; returns ``out``.

    ``demos`` indexes the demonstrations (default: the ``first`` N, or all). Shorter ones are padded with
    their last pose. The task comes from the dataset's ``env_args`` unless ``task_name``/``task_kwargs``
    are given. Raises ``ValueError`` for an index out of range.
    """
    from warp_assembly.demos.dataset import load_demos
    from warp_assembly.tasks.library import make_task

    ds = load_demos(dataset)
    n = len(ds.demos)
    idx = list(range(min(first or n, n))) if demos is None else demos
    bad = [i for i in idx if not 0 <= i < n]
    if bad:
        raise ValueError(f"demo indices {bad} out of range: {dataset} holds {n} demonstrations")
    env_kwargs = ds.env_args.get("env_kwargs", {})
    name = task_name or ds.env_args.get("env_name")
    kwargs = task_kwargs if task_kwargs is not None else env_kwargs.get("task_kwargs", {})
    task = make_task(name, **kwargs)
    T = max(len(ds.demos[i].x) for i in idx)
    x = np.stack([np.concatenate([ds.demos[i].x, np.repeat(ds.demos[i].x[-1:], T - len(ds.demos[i].x), 0)])
                  for i in idx], axis=1)
    dt = float(np.median(np.diff(ds.demos[idx[0]].t))) if len(ds.demos[idx[0]].t) > 1 else 0.01
    return record_batch(out, task, x, dt, labels=[ds.keys[i] for i in idx], application_id="demonstrations")
