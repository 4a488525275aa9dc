"""HDF5 demonstration datasets in robomimic's layout (thesis sections 3.2.3, 5.1.1 and 5.1.6).

One file holds every demonstration ``xi`` of a task as a sequence of 100 Hz frames. Frame ``t`` holds the
state ``x_t``, ``x_dot_t`` *before* the step and the wrench ``f_h_t`` applied during ``[t, t + dt)``, so
re-simulating ``f_h`` from ``x[0]`` reproduces ``x[1:]``; the last frame is the final state and its ``f_h`` is
zero. The observation of frame ``t`` is what a policy has when it must choose ``f_h_t``: the state and the
wrench applied *before* the frame, ``f_h_prev_t = f_h_{t-1}`` (a skill's ``f_h_prev``, section 3.3.5); the
action is ``f_h_t`` itself. Layout version 2 (``data.attrs["layout_version"]``)::

    data                      attrs: total (frames in all demos), env_args (JSON, robomimic style),
                                     layout_version = 2, action_scale (6,) [N, N m] when every demo has one
    data/demo_<i>             attrs: num_samples, task, start_pose, operator, sim_params, seed,
                                     duration_s, success, order (+ action_scale, extra (JSON), if any)
    data/demo_<i>/obs/x         (T, 7) float32  pose of A in O, [x, y, z, qw, qx, qy, qz]        [m]
    data/demo_<i>/obs/x_dot     (T, 6) float32  twist of A in O, [v, omega]                     [m/s, rad/s]
    data/demo_<i>/obs/f_h_prev  (T, 6) float32  wrench in A_o applied during [t - dt, t)        [N, N m]
                                                (row 0: before the demo began, zero from rest)
    data/demo_<i>/obs/t         (T,)   float64  time of each frame since the demo began        [s]
    data/demo_<i>/actions       (T, 6) float32  wrench f_h in A_o applied during [t, t + dt)    [N, N m]
    data/demo_<i>/rewards       (T,)   float32  1 on the last frame of a successful demo, else 0
    data/demo_<i>/dones         (T,)   uint8    1 on the last frame
    mask/train, mask/valid    byte strings of demo keys (robomimic filter keys)
    mask/q0_q1 ... q3_inf     demos by duration quartile (section 5.1.6); mask.attrs duration_quartiles_s

``obs/f_h_prev[1:] == actions[:-1]`` exactly. ``action_scale`` is the teach device's componentwise bound
``[f, f, f, tau, tau, tau]`` (section 3.2.3), so ``actions / action_scale`` lies in ``[-1, 1]``
(:func:`normalise_actions`). Layout 1 (files without the attribute, written before it) stored the action
again as the observation ``obs/f_h``; :func:`load_demos` reads both. :func:`export_robomimic` writes a copy at
a skill's stride with normalised actions, for training with robomimic itself. ``t`` is float64 because
float32 loses 10 ms resolution after a few hours of accumulated time.

Files are written atomically (temporary file in the same folder, then ``os.replace``): a writer killed
mid-way leaves the previous file intact.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from assembly_common.atomic_io import atomic_write

#: the layout this module writes (``data.attrs["layout_version"]``); a file without the attribute is layout 1
LAYOUT_VERSION = 2
#: the layouts :func:`load_demos` reads
READABLE_LAYOUTS = (1, 2)
#: observation keys and widths of layout 2
OBS_DIMS = {"x": 7, "x_dot": 6, "f_h_prev": 6}
# layout 1 observed the action itself, f_h, where layout 2 observes f_h_prev
_OBS_DIMS_V1 = {"x": 7, "x_dot": 6, "f_h": 6}
WRENCH_DIM = 6
QUALITY_MASKS = ("q0_q1", "q1_q2", "q2_q3", "q3_inf")
REQUIRED_META = ("task", "start_pose", "seed", "success")
ENV_TYPE = "warp_assembly"
# Far above any teach-device bound (thesis: 34 N / 3.4 N m): catches wrong units (mN, N mm), not style.
F_H_SANITY_LIMIT = 1.0e4
# float32 storage keeps unit quaternions to ~1e-7; anything worse is not a unit quaternion.
QUAT_NORM_TOL = 1.0e-3
# a wrench clipped at the device bound in float32 may exceed a float64 bound by a rounding step
SCALE_RTOL = 1.0e-6

_DEMO_KEY = re.compile(r"^demo_(\d+)$")
_STORED_META = ("task", "start_pose", "operator", "sim_params", "seed", "duration_s", "success", "order")
# metadata stored as its own attribute when a demo has it
_OPTIONAL_META = ("action_scale",)


class DatasetError(ValueError):
    """A dataset file or a demonstration does not have the expected layout, shape, dtype or units."""


@dataclass
class Demo:
    """One demonstration ``xi``: ``T`` frames at the simulator's frame rate (100 Hz).

    Attributes:
        x: ``(T, 7)`` pose of A in O, ``[x, y, z, qw, qx, qy, qz]`` [m].
        x_dot: ``(T, 6)`` twist of A in O, ``[v, omega]`` [m/s, rad/s].
        f_h: ``(T, 6)`` wrench ``f^h`` applied in A_o during the step after frame ``t`` [N, N m]: the action
            of frame ``t`` (the file's ``actions``).
        t: ``(T,)`` time of each frame since the demonstration began [s].
        meta: ``task`` (str), ``start_pose`` ``(7,)``, ``seed`` (int), ``success`` (bool) are
            required to write; optional ``operator`` and ``sim_params`` (JSON-serialisable dicts),
            ``duration_s`` (default ``t[-1] - t[0]``), ``action_scale`` ``(6,)`` (the teach device's
            componentwise bound on ``f_h`` [N, N m]); any other key is kept as JSON in ``extra``.
            Loading adds ``order``, the demo's index in order of creation.
        f_h_initial: ``(6,)`` wrench applied during the frame before the first one [N, N m]; ``None`` is zero,
            a demonstration that starts at rest (both recorders' do).
    """

    x: np.ndarray
    x_dot: np.ndarray
    f_h: np.ndarray
    t: np.ndarray
    meta: dict = field(default_factory=dict)
    f_h_initial: np.ndarray | None = None

    @property
    def num_samples(self) -> int:
        """Number of frames ``T``."""
        return int(np.shape(self.t)[0])

    @property
    def f_h_prev(self) -> np.ndarray:
        """``(T, 6)`` float32 wrench applied before each frame [N, N m]: ``f_h_initial`` (zero if ``None``),
        then ``f_h[:-1]``. The observation a policy has when it chooses ``f_h[t]`` (the file's ``obs/f_h_prev``)."""
        f_h = _as_numpy(self.f_h, np.float32)
        first = np.zeros(WRENCH_DIM, np.float32) if self.f_h_initial is None else _as_numpy(self.f_h_initial, np.float32)
        return np.concatenate([first.reshape(1, WRENCH_DIM), f_h[:-1]], axis=0)


@dataclass
class DemoDataset:
    """Demonstrations loaded from one file.

    Attributes:
        demos: the loaded demonstrations, in order of creation.
        env_args: ``{"env_name": task, "type": ..., "env_kwargs": {...}}`` (robomimic's env metadata).
        masks: every filter key of the file, name -> demo keys.
        keys: the demo keys of ``demos`` (``"demo_<i>"``), same order.
        layout_version: the file's layout (1 or 2, see the module docstring).
        action_scale: ``(6,)`` the file's action scale [N, N m] (the device bound every demo shares), or
            ``None`` where the file has none (layout 1, or demos without one or with different ones).
    """

    demos: list[Demo]
    env_args: dict
    masks: dict[str, list[str]]
    keys: list[str]
    layout_version: int = LAYOUT_VERSION
    action_scale: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.demos)

    def durations(self) -> np.ndarray:
        """``(N,)`` durations of the demonstrations [s]."""
        return np.array([d.meta["duration_s"] for d in self.demos], dtype=np.float64)


def make_env_args(task: str, sim_params: Mapping[str, Any] | Any) -> dict:
    """robomimic-style env metadata for a task simulated with ``sim_params`` (a dict or dataclass)."""
    return {"env_name": str(task), "type": ENV_TYPE, "env_kwargs": _to_jsonable(sim_params)}


def action_scale_from_limits(force_limit: float, torque_limit: float) -> np.ndarray:
    """``(6,)`` float64 action scale ``[f, f, f, tau, tau, tau]`` of a teach device bounded componentwise by
    ``force_limit`` [N] and ``torque_limit`` [N m] (a task's ``force_limit`` / ``torque_limit``, section 3.2.3)."""
    return _check_scale([force_limit] * 3 + [torque_limit] * 3, "action scale")


def normalise_actions(actions: np.ndarray, action_scale: Sequence[float] | np.ndarray) -> np.ndarray:
    """Wrenches ``actions (..., 6)`` [N, N m] divided by ``action_scale (6,)`` [N, N m]: float32 in ``[-1, 1]``,
    the range robomimic's GMM head squashes its means into.

    A component beyond its scale by more than the float32 rounding of a clipped wrench (``SCALE_RTOL``) is an
    error, not clipped: the scale would not be the device's bound. Within that slack it is set to ±1.

    Raises:
        DatasetError: ``actions`` not ``(..., 6)`` or beyond the scale; a scale not six positive finite values.
    """
    scale = _check_scale(action_scale, "action_scale")
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim < 1 or a.shape[-1] != WRENCH_DIM:
        raise DatasetError(f"expected actions of shape (..., {WRENCH_DIM}), got {a.shape}")
    out = a / scale
    if out.size and float(np.max(np.abs(out))) > 1.0 + SCALE_RTOL:
        axis = int(np.unravel_index(np.argmax(np.abs(out)), out.shape)[-1])
        raise DatasetError(
            f"an action reaches {float(np.max(np.abs(out))):.6g} x action_scale on axis {axis} "
            f"(scale {scale[axis]:g}): the scale is not the bound of the device that applied these wrenches"
        )
    return np.clip(out, -1.0, 1.0).astype(np.float32)


def denormalise_actions(actions: np.ndarray, action_scale: Sequence[float] | np.ndarray) -> np.ndarray:
    """Normalised actions ``(..., 6)`` (as :func:`normalise_actions` gives) back to wrenches [N, N m], float32:
    ``actions · action_scale (6,)``. A policy trained on normalised actions applies this to its output."""
    scale = _check_scale(action_scale, "action_scale")
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim < 1 or a.shape[-1] != WRENCH_DIM:
        raise DatasetError(f"expected actions of shape (..., {WRENCH_DIM}), got {a.shape}")
    return (a * scale).astype(np.float32)


def duration_quartiles(durations: np.ndarray) -> np.ndarray:
    """``(3,)`` quartiles ``Q1, Q2, Q3`` of ``(N,)`` durations [s] (Fig. 5.1)."""
    durations = np.asarray(durations, dtype=np.float64)
    if durations.ndim != 1 or durations.size == 0:
        raise DatasetError(f"expected a non-empty (N,) array of durations, got shape {durations.shape}")
    return np.quantile(durations, [0.25, 0.5, 0.75])


def quartile_bin(durations: np.ndarray, quartiles: np.ndarray) -> np.ndarray:
    """``(N,)`` index into ``QUALITY_MASKS`` for each duration: ``d <= Q1`` -> 0, ..., ``d > Q3`` -> 3."""
    return np.searchsorted(np.asarray(quartiles), np.asarray(durations), side="left")


def write_demos(
    path: str | os.PathLike,
    demos: Sequence[Demo],
    env_args: dict,
    *,
    append: bool = True,
    valid_fraction: float = 0.1,
    seed: int = 0,
) -> None:
    """Write demonstrations to an HDF5 file (layout 2) atomically, appending to it by default.

    With ``append`` and an existing file, that file is validated, its demos are copied first and the new
    ones get the next keys; its ``env_args`` must equal ``env_args``. A layout-1 file's demos are rewritten in
    layout 2 (the same frames and metadata). Masks are recomputed over all demos:
    ``train``/``valid`` keep every earlier assignment and draw the new demos' so that about
    ``valid_fraction`` of all demos are in ``valid`` (at least one once there are two demos), with a
    generator derived from ``seed`` and the first new key; duration-quartile masks are recomputed. The file's
    ``action_scale`` is written when every demo has the same ``meta["action_scale"]``.

    Raises:
        DatasetError: a demo with wrong shapes, dtypes, non-finite values, missing metadata or a wrench beyond
            its ``action_scale``; an existing file that is corrupt or holds another environment.
    """
    path = Path(path)
    if not 0.0 <= valid_fraction < 1.0:
        raise DatasetError(f"valid_fraction must be in [0, 1), got {valid_fraction}")
    env_args = _check_env_args(_to_jsonable(env_args), "env_args")
    checked = [_check_demo(d, f"demos[{i}]", env_args) for i, d in enumerate(demos)]

    old: DemoDataset | None = None
    old_keys: list[str] = []
    old_valid: set[str] = set()
    if append and path.exists():
        old = load_demos(path)
        if old.env_args != env_args:
            raise DatasetError(
                f"{path}: cannot append, its env_args {old.env_args} differ from the new {env_args}"
            )
        old_keys = old.keys
        masks = old.masks
        if "train" in masks and "valid" in masks and set(masks["train"]) | set(masks["valid"]) == set(old_keys):
            old_valid = set(masks["valid"])
        else:
            old_valid = _draw_valid(old_keys, set(), valid_fraction, seed, 0)
    if not old_keys and not checked:
        raise DatasetError(f"{path}: no demonstrations to write")

    first_new = _key_index(old_keys[-1]) + 1 if old_keys else 0
    new_keys = [f"demo_{first_new + j}" for j in range(len(checked))]
    keys = old_keys + new_keys
    valid = _draw_valid(new_keys, old_valid, valid_fraction, seed, first_new, n_total=len(keys))
    all_demos = (old.demos if old is not None else []) + checked
    durations = np.array([d.meta["duration_s"] for d in all_demos])
    scale = _common_scale(all_demos)

    def write(tmp: str) -> None:
        with h5py.File(tmp, "w") as dst:
            data = dst.create_group("data")
            total = 0
            if old is not None and old.layout_version == LAYOUT_VERSION:
                with h5py.File(path, "r") as src:
                    for key in old_keys:
                        src.copy(src["data"][key], data, name=key)
                        total += int(src["data"][key].attrs["num_samples"])
            elif old is not None:  # an older layout: its demos as loaded, in this layout
                for key, demo in zip(old_keys, old.demos):
                    _write_demo_group(data, key, demo, order=_key_index(key))
                    total += demo.num_samples
            for key, demo in zip(new_keys, checked):
                _write_demo_group(data, key, demo, order=_key_index(key))
                total += demo.num_samples
            _write_data_attrs(data, total, env_args, scale)
            _write_masks(dst, keys, valid, durations)

    atomic_write(path, write)


def load_demos(path: str | os.PathLike, mask: str | None = None) -> DemoDataset:
    """Load and validate a dataset, all of it or the demos of filter key ``mask`` (e.g. ``"train"``).

    Reads layouts 1 and 2. Checks the robomimic layout, shapes, dtypes (float32 observations and actions,
    float64 ``t``), finite values, unit quaternions, ``|f_h| <= F_H_SANITY_LIMIT`` and within a stored
    ``action_scale``, increasing ``t``, the pairing of observation and action (layout 1: ``actions == obs/f_h``;
    layout 2: ``obs/f_h_prev[1:] == actions[:-1]``, no ``obs/f_h``) and the ``num_samples``/``total`` counts.

    Raises:
        DatasetError: the file is missing, not HDF5, truncated, foreign, of an unknown layout version, a
            robomimic export (:func:`export_robomimic`) or inconsistent; the message says what was expected
            and what was found.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: no such dataset file")
    try:
        fh = h5py.File(path, "r")
    except OSError as err:
        raise DatasetError(f"{path}: not a readable HDF5 file (truncated, corrupt or not HDF5): {err}") from err
    with fh:
        try:
            return _read(fh, path, mask)
        except DatasetError:
            raise
        except (OSError, KeyError, ValueError, TypeError) as err:
            raise DatasetError(f"{path}: unreadable dataset content ({type(err).__name__}: {err})") from err


def export_robomimic(
    source: str | os.PathLike,
    dest: str | os.PathLike,
    stride: int = 10,
    *,
    normalise: bool = True,
    all_phases: bool = False,
    action_scale: Sequence[float] | np.ndarray | None = None,
) -> dict:
    """Write, atomically, a copy of dataset ``source`` at a skill's ``stride`` for training with robomimic.

    robomimic has no stride: its ``seq_length`` counts file frames, so at 100 Hz its default 10-step horizon is
    0.1 s of history against a stride-10 skill's N = 25 network steps (2.5 s). Export step ``k`` of a demo at
    phase ``j`` is source frame ``j + k · stride``: ``obs/x``, ``obs/x_dot``, ``obs/t`` (time since the source
    demo began [s]) of that frame; ``actions[k]`` the wrench applied from that frame on (held for ``stride``
    frames in a closed loop at that rate; a point sample, as the skill's sampler labels), and ``obs/f_h_prev[k]``
    the wrench held before it: ``actions[k - 1]``, at ``k = 0`` the wrench applied just before frame ``j``
    (source frame ``j - 1``, zero from rest). With ``normalise`` both are divided by ``action_scale``
    (:func:`normalise_actions`), so ``f_h_prev[k] == actions[k - 1]`` holds in the file either way.
    ``obs/x_prev``, ``obs/x_dot_prev`` are the previous step's state (``x[k - 1]``; row 0: ``x[0]``): observed
    with ``f_h_prev`` instead of ``x``, ``x_dot`` they give the pairing the project's skills train on, which
    works in closed loop where the same-step state does not (docs/datasets.md, "Training with robomimic").

    ``all_phases`` writes every phase ``j = 0 … stride - 1`` of each demo as its own demo (``stride`` times the
    training windows the skill's sampler sees, whose pivots fall on any frame), else phase 0 only. Each export
    demo keeps the source demo's metadata plus ``source_demo`` and ``phase`` (in ``extra``); all phases of a
    source demo share its masks, so ``train`` and ``valid`` stay disjoint. ``data.attrs["export"]`` (JSON)
    records the source and settings, ``action_scale`` the scale; :func:`load_demos` refuses the export
    (train the project's skills on the source).

    Args:
        source: a layout 1 or 2 dataset.
        dest: the export's path (not ``source``).
        stride: source frames per export step (a skill's ``stride``; 10 for the 10 Hz skills on 100 Hz data).
        normalise: divide actions and ``f_h_prev`` by the action scale.
        all_phases: export every phase of each demo.
        action_scale: ``(6,)`` [N, N m]; default the source's ``action_scale`` (required if it has none).

    Returns:
        A JSON-ready summary: ``dataset``, ``source``, ``stride``, ``step_s``, ``phases``, ``demos``,
        ``frames``, ``normalised``, ``action_scale``.

    Raises:
        DatasetError: a bad source, ``dest == source``, ``stride < 1``, no action scale, or an action beyond it.
    """
    source, dest = Path(source), Path(dest)
    if not isinstance(stride, (int, np.integer)) or isinstance(stride, bool) or stride < 1:
        raise DatasetError(f"stride must be an integer >= 1 source frames, got {stride!r}")
    stride = int(stride)
    if dest.resolve() == source.resolve():
        raise DatasetError(f"{dest}: the export must not overwrite its source")
    ds = load_demos(source)
    if action_scale is not None:
        scale = _check_scale(action_scale, "action_scale")
    elif ds.action_scale is not None:
        scale = ds.action_scale
    else:
        raise DatasetError(
            f"{source}: stores no action_scale (layout {ds.layout_version}, or demos without a common device bound); "
            "pass action_scale=[f, f, f, tau, tau, tau] [N, N m], the teach device's bounds (toy brick: 34 N, 3.4 N m)"
        )
    for key, demo in zip(ds.keys, ds.demos):
        _check_within_scale(demo.f_h, demo.f_h_initial, scale, f"{source}: data/{key}")

    out_demos: list[Demo] = []
    source_of: list[str] = []
    for key, demo in zip(ds.keys, ds.demos):
        for phase in range(stride if all_phases else 1):
            if phase >= demo.num_samples:
                break
            idx = np.arange(phase, demo.num_samples, stride)
            before = demo.f_h[phase - 1] if phase > 0 else demo.f_h_initial
            meta = {k: v for k, v in demo.meta.items() if k != "order"}
            meta.update(start_pose=demo.x[phase].astype(np.float64), duration_s=float(demo.t[idx[-1]] - demo.t[idx[0]]),
                        source_demo=key, phase=phase)
            out_demos.append(Demo(x=demo.x[idx], x_dot=demo.x_dot[idx], f_h=demo.f_h[idx], t=demo.t[idx], meta=meta,
                                  f_h_initial=before))
            source_of.append(key)
    keys = [f"demo_{i}" for i in range(len(out_demos))]
    member_of = {name: set(members) for name, members in ds.masks.items()}
    masks = {name: [k for k, src in zip(keys, source_of) if src in members] for name, members in member_of.items()}
    periods = [float(np.median(np.diff(d.t))) for d in ds.demos if d.num_samples > 1]
    # rounded: the frame times are float sums, their differences off by ~1e-15 s
    step_s = round(stride * float(np.median(periods)), 9) if periods else None
    settings = {"source": source.name, "source_layout_version": ds.layout_version, "stride": stride,
                "step_s": step_s, "all_phases": bool(all_phases), "normalised": bool(normalise)}

    def write(tmp: str) -> None:
        with h5py.File(tmp, "w") as dst:
            data = dst.create_group("data")
            for i, (key, demo) in enumerate(zip(keys, out_demos)):
                _write_demo_group(data, key, demo, order=i, normalise_by=scale if normalise else None)
                # the state of the previous step (row 0: the first step's own, a start from rest): with f_h_prev,
                # the rows the project's skills are trained on (docs/skill_model.md, "Which wrench with which state")
                for name in ("x", "x_dot"):
                    arr = getattr(demo, name)
                    data[key]["obs"].create_dataset(f"{name}_prev", data=np.concatenate([arr[:1], arr[:-1]]))
            _write_data_attrs(data, sum(d.num_samples for d in out_demos), ds.env_args, scale)
            data.attrs["export"] = json.dumps(settings, sort_keys=True)
            grp = dst.create_group("mask")
            for name, members in masks.items():
                grp.create_dataset(name, data=np.array(members, dtype="S"))
            grp.attrs["duration_quartiles_s"] = duration_quartiles(ds.durations())

    atomic_write(dest, write)
    return {"dataset": os.fspath(dest), **settings, "source": os.fspath(source), "phases": stride if all_phases else 1,
            "demos": len(out_demos), "frames": int(sum(d.num_samples for d in out_demos)),
            "action_scale": scale.tolist()}


def _read(fh: h5py.File, path: Path, mask: str | None) -> DemoDataset:
    if not isinstance(fh.get("data"), h5py.Group):
        raise DatasetError(
            f"{path}: expected a group 'data' (robomimic layout), found top-level entries {sorted(fh.keys())}"
        )
    data = fh["data"]
    for attr in ("total", "env_args"):
        if attr not in data.attrs:
            raise DatasetError(f"{path}: expected attribute data.attrs[{attr!r}], found {sorted(data.attrs)}")
    version = _layout_version(data, path)
    if "export" in data.attrs:
        raise DatasetError(
            f"{path}: a robomimic export ({_as_str(data.attrs['export'])}), for robomimic's loaders only: its steps "
            "are strided and its actions may be normalised; load the 100 Hz dataset it was exported from"
        )
    try:
        env_args = json.loads(_as_str(data.attrs["env_args"]))
    except json.JSONDecodeError as err:
        raise DatasetError(f"{path}: data.attrs['env_args'] is not JSON: {err}") from err
    env_args = _check_env_args(env_args, f"{path}: data.attrs['env_args']")

    bad = [k for k in data.keys() if not _DEMO_KEY.match(k)]
    if bad:
        raise DatasetError(f"{path}: expected only 'demo_<i>' groups under 'data', found {bad[:5]}")
    all_keys = sorted(data.keys(), key=_key_index)

    masks: dict[str, list[str]] = {}
    if "mask" in fh:
        for name, ds in fh["mask"].items():
            masks[name] = [_as_str(k) for k in np.asarray(ds[()]).reshape(-1)]
            unknown = sorted(set(masks[name]) - set(all_keys))
            if unknown:
                raise DatasetError(f"{path}: mask/{name} names demos that are not in 'data': {unknown[:5]}")
    if mask is None:
        keys = all_keys
    elif mask in masks:
        keys = sorted(masks[mask], key=_key_index)
    else:
        raise DatasetError(f"{path}: no filter key mask/{mask}; the file has {sorted(masks)}")

    demos = [_read_demo(data[k], f"{path}: data/{k}", version) for k in keys]
    total = sum(int(data[k].attrs.get("num_samples", -1)) for k in all_keys)
    if int(data.attrs["total"]) != total:
        raise DatasetError(f"{path}: data.attrs['total'] = {int(data.attrs['total'])}, but the demos hold {total} frames")
    scale = None
    if "action_scale" in data.attrs:
        scale = _check_scale(data.attrs["action_scale"], f"{path}: data.attrs['action_scale']")
        for k, d in zip(keys, demos):
            if not np.array_equal(d.meta.get("action_scale"), scale):
                raise DatasetError(f"{path}: data/{k} has action_scale {d.meta.get('action_scale')}, the file {scale}")
    return DemoDataset(demos=demos, env_args=env_args, masks=masks, keys=keys, layout_version=version,
                       action_scale=scale)


def _layout_version(data: h5py.Group, path: Path) -> int:
    """The file's layout: 1 without the attribute (files from before it), else the attribute, if readable."""
    if "layout_version" not in data.attrs:
        return 1
    raw = data.attrs["layout_version"]
    version = int(raw) if np.ndim(raw) == 0 and np.issubdtype(np.asarray(raw).dtype, np.integer) else None
    if version not in READABLE_LAYOUTS:
        raise DatasetError(
            f"{path}: data.attrs['layout_version'] = {raw!r}; this code reads layouts {list(READABLE_LAYOUTS)} "
            "(a file from a newer version of warp_assembly.demos.dataset?)"
        )
    return version


def _read_demo(grp: h5py.Group, where: str, version: int) -> Demo:
    if "obs" not in grp or "actions" not in grp:
        raise DatasetError(f"{where}: expected 'obs' and 'actions', found {sorted(grp.keys())}")
    obs = grp["obs"]
    dims = _OBS_DIMS_V1 if version == 1 else OBS_DIMS
    missing = [k for k in (*dims, "t") if k not in obs]
    if missing:
        raise DatasetError(f"{where}/obs: missing {missing} (layout {version}), found {sorted(obs.keys())}")
    if version >= 2 and "f_h" in obs:
        raise DatasetError(f"{where}/obs: layout {version} has no obs/f_h: the applied wrench is the action, "
                           "and observed it would hand the label to the policy")
    arrays = {k: obs[k][()] for k in (*dims, "t")}
    arrays["actions"] = grp["actions"][()]
    for k in (*dims, "actions"):
        if arrays[k].dtype != np.float32:
            raise DatasetError(f"{where}/{'obs/' if k != 'actions' else ''}{k}: expected dtype float32, found {arrays[k].dtype}")
    if arrays["t"].dtype != np.float64:
        raise DatasetError(f"{where}/obs/t: expected dtype float64, found {arrays['t'].dtype}")
    f_h, actions, f_h_initial = arrays["actions"], arrays["actions"], None
    if version == 1:
        f_h = arrays["f_h"]
        _check_arrays(arrays["x"], arrays["x_dot"], f_h, arrays["t"], where)
        if actions.shape != f_h.shape or not np.array_equal(actions, f_h):
            raise DatasetError(f"{where}/actions: expected a copy of obs/f_h {f_h.shape}, found {actions.shape} differing")
    else:
        _check_arrays(arrays["x"], arrays["x_dot"], actions, arrays["t"], where)
        prev = arrays["f_h_prev"]
        if prev.shape != actions.shape:
            raise DatasetError(f"{where}/obs/f_h_prev: expected shape {actions.shape}, found {prev.shape}")
        if not np.array_equal(prev[1:], actions[:-1]):
            frame = 1 + int(np.argmax(np.any(prev[1:] != actions[:-1], axis=1)))
            raise DatasetError(f"{where}/obs/f_h_prev: expected actions shifted by one frame (f_h_prev[t] = "
                               f"actions[t - 1]), frame {frame} differs")
        f_h_initial = _check_initial(prev[0], f"{where}/obs/f_h_prev[0]")
    n = int(grp.attrs.get("num_samples", -1))
    if n != arrays["t"].shape[0]:
        raise DatasetError(f"{where}: attrs['num_samples'] = {n}, but the frames number {arrays['t'].shape[0]}")

    missing = [k for k in _STORED_META if k not in grp.attrs]
    if missing:
        raise DatasetError(f"{where}: missing metadata attributes {missing}")
    meta: dict[str, Any] = {
        "task": _as_str(grp.attrs["task"]),
        "start_pose": np.asarray(grp.attrs["start_pose"], dtype=np.float64),
        "operator": json.loads(_as_str(grp.attrs["operator"])),
        "sim_params": json.loads(_as_str(grp.attrs["sim_params"])),
        "seed": int(grp.attrs["seed"]),
        "duration_s": float(grp.attrs["duration_s"]),
        "success": bool(grp.attrs["success"]),
        "order": int(grp.attrs["order"]),
    }
    if meta["start_pose"].shape != (7,):
        raise DatasetError(f"{where}: attrs['start_pose'] expected shape (7,), found {meta['start_pose'].shape}")
    if "action_scale" in grp.attrs:
        meta["action_scale"] = _check_scale(grp.attrs["action_scale"], f"{where}: attrs['action_scale']")
        _check_within_scale(f_h, f_h_initial, meta["action_scale"], where)
    if "extra" in grp.attrs:
        meta.update(json.loads(_as_str(grp.attrs["extra"])))
    return Demo(x=arrays["x"], x_dot=arrays["x_dot"], f_h=f_h, t=arrays["t"], meta=meta, f_h_initial=f_h_initial)


def _check_arrays(x: np.ndarray, x_dot: np.ndarray, f_h: np.ndarray, t: np.ndarray, where: str) -> None:
    if t.ndim != 1 or t.shape[0] < 1:
        raise DatasetError(f"{where}: expected t of shape (T,) with T >= 1, got {t.shape}")
    n = t.shape[0]
    for name, arr, width in (("x", x, 7), ("x_dot", x_dot, 6), ("f_h", f_h, WRENCH_DIM)):
        if arr.shape != (n, width):
            raise DatasetError(f"{where}: expected {name} of shape ({n}, {width}), got {arr.shape}")
    for name, arr in (("x", x), ("x_dot", x_dot), ("f_h", f_h), ("t", t)):
        if not np.issubdtype(arr.dtype, np.floating):
            raise DatasetError(f"{where}: expected {name} of a floating dtype, got {arr.dtype}")
        if not np.all(np.isfinite(arr)):
            bad = int(np.argmax(~np.isfinite(arr).reshape(n, -1).all(axis=1)))
            raise DatasetError(f"{where}: {name} has non-finite values (first at frame {bad})")
    qnorm = np.linalg.norm(x[:, 3:].astype(np.float64), axis=1)
    worst = int(np.argmax(np.abs(qnorm - 1.0)))
    if abs(qnorm[worst] - 1.0) > QUAT_NORM_TOL:
        raise DatasetError(
            f"{where}: x[:, 3:] must be unit quaternions [qw, qx, qy, qz]; frame {worst} has norm {qnorm[worst]:.6f}"
        )
    peak = float(np.max(np.abs(f_h)))
    if peak > F_H_SANITY_LIMIT:
        raise DatasetError(
            f"{where}: |f_h| reaches {peak:.3g}, above the sanity limit {F_H_SANITY_LIMIT:g} N / N m (units?)"
        )
    if n > 1 and not np.all(np.diff(t) > 0):
        raise DatasetError(f"{where}: t must be strictly increasing")


def _check_initial(value: Any, where: str) -> np.ndarray | None:
    """A wrench applied before the first frame ``(6,)`` as float32, ``None`` for zero (a start from rest)."""
    if value is None:
        return None
    arr = _as_numpy(value, np.float32)
    if arr.shape != (WRENCH_DIM,) or not np.all(np.isfinite(arr)):
        raise DatasetError(f"{where}: expected a finite ({WRENCH_DIM},) wrench, got shape {arr.shape}")
    if float(np.max(np.abs(arr))) > F_H_SANITY_LIMIT:
        raise DatasetError(f"{where}: reaches {float(np.max(np.abs(arr))):.3g}, above the sanity limit "
                           f"{F_H_SANITY_LIMIT:g} N / N m (units?)")
    return None if not arr.any() else arr


def _check_scale(value: Any, where: str) -> np.ndarray:
    try:
        scale = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise DatasetError(f"{where}: expected six positive values [N, N N, N, N m, N m, N m], got {value!r}") from err
    if scale.shape != (WRENCH_DIM,) or not np.all(np.isfinite(scale)) or not np.all(scale > 0):
        raise DatasetError(f"{where}: expected six positive finite values [f, f, f, tau, tau, tau] in N and N m, "
                           f"got {scale.tolist()}")
    return scale


def _check_within_scale(f_h: np.ndarray, f_h_initial: np.ndarray | None, scale: np.ndarray, where: str) -> None:
    """``f_h (T, 6)`` and ``f_h_initial (6,)`` within the device bound ``scale (6,)``, up to float32 rounding."""
    rows = f_h if f_h_initial is None else np.vstack([f_h, f_h_initial])
    over = np.abs(rows.astype(np.float64)) > scale * (1.0 + SCALE_RTOL)
    if over.any():
        frame, axis = (int(i) for i in np.argwhere(over)[0])
        raise DatasetError(f"{where}: f_h reaches {float(rows[frame, axis]):.6g} on axis {axis} (frame {frame}), "
                           f"beyond its action_scale {scale[axis]:g}: the device cannot have applied it")


def _common_scale(demos: Sequence[Demo]) -> np.ndarray | None:
    """The action scale every demo shares, or ``None`` (some have none, or they differ)."""
    scales = [d.meta.get("action_scale") for d in demos]
    if not scales or any(s is None for s in scales) or any(not np.array_equal(s, scales[0]) for s in scales):
        return None
    return np.asarray(scales[0], dtype=np.float64)


def _check_demo(demo: Demo, where: str, env_args: dict) -> Demo:
    if not isinstance(demo, Demo):
        raise DatasetError(f"{where}: expected a Demo, got {type(demo).__name__}")
    x, x_dot, f_h = (_as_numpy(getattr(demo, k), np.float32) for k in ("x", "x_dot", "f_h"))
    t = _as_numpy(demo.t, np.float64)
    _check_arrays(x, x_dot, f_h, t, where)
    f_h_initial = _check_initial(demo.f_h_initial, f"{where}: f_h_initial")
    meta = dict(demo.meta)
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        raise DatasetError(f"{where}: meta lacks required keys {missing}; it has {sorted(meta)}")
    start = _as_numpy(meta["start_pose"], np.float64)
    if start.shape != (7,) or not np.all(np.isfinite(start)):
        raise DatasetError(f"{where}: meta['start_pose'] expected a finite (7,) pose, got shape {start.shape}")
    if not isinstance(meta["task"], str) or not meta["task"]:
        raise DatasetError(f"{where}: meta['task'] expected a non-empty str, got {meta['task']!r}")
    if meta["task"] != env_args["env_name"]:
        raise DatasetError(f"{where}: meta['task'] = {meta['task']!r} but env_args['env_name'] = {env_args['env_name']!r}")
    meta["start_pose"] = start
    meta["seed"] = int(meta["seed"])
    meta["success"] = bool(meta["success"])
    meta["duration_s"] = float(meta.get("duration_s", t[-1] - t[0]))
    if not np.isfinite(meta["duration_s"]) or meta["duration_s"] < 0:
        raise DatasetError(f"{where}: meta['duration_s'] expected finite and >= 0, got {meta['duration_s']}")
    meta["operator"] = _to_jsonable(meta.get("operator", {}))
    meta["sim_params"] = _to_jsonable(meta.get("sim_params", env_args["env_kwargs"]))
    if meta.get("action_scale") is not None:
        meta["action_scale"] = _check_scale(_as_numpy(meta["action_scale"], np.float64), f"{where}: meta['action_scale']")
        _check_within_scale(f_h, f_h_initial, meta["action_scale"], where)
    else:
        meta.pop("action_scale", None)
    meta.pop("order", None)  # assigned by the writer: the index in order of creation
    return Demo(x=x, x_dot=x_dot, f_h=f_h, t=t, meta=meta, f_h_initial=f_h_initial)


def _write_demo_group(data: h5py.Group, key: str, demo: Demo, order: int,
                      normalise_by: np.ndarray | None = None) -> None:
    """Write a validated ``demo`` as ``data/<key>`` (layout 2); with ``normalise_by`` (6,) its ``actions`` and
    ``obs/f_h_prev`` are divided by that scale (:func:`normalise_actions`)."""
    grp = data.create_group(key)
    obs = grp.create_group("obs")
    actions, prev = demo.f_h, demo.f_h_prev
    if normalise_by is not None:
        actions, prev = normalise_actions(actions, normalise_by), normalise_actions(prev, normalise_by)
    obs.create_dataset("x", data=demo.x)
    obs.create_dataset("x_dot", data=demo.x_dot)
    obs.create_dataset("f_h_prev", data=prev)
    obs.create_dataset("t", data=demo.t)
    grp.create_dataset("actions", data=actions)
    n = demo.num_samples
    rewards = np.zeros(n, dtype=np.float32)
    rewards[-1] = float(demo.meta["success"])
    dones = np.zeros(n, dtype=np.uint8)
    dones[-1] = 1
    grp.create_dataset("rewards", data=rewards)
    grp.create_dataset("dones", data=dones)
    meta = demo.meta
    grp.attrs["num_samples"] = np.int64(n)
    grp.attrs["task"] = meta["task"]
    grp.attrs["start_pose"] = meta["start_pose"]
    grp.attrs["operator"] = json.dumps(meta["operator"], sort_keys=True)
    grp.attrs["sim_params"] = json.dumps(meta["sim_params"], sort_keys=True)
    grp.attrs["seed"] = np.int64(meta["seed"])
    grp.attrs["duration_s"] = np.float64(meta["duration_s"])
    grp.attrs["success"] = np.bool_(meta["success"])
    grp.attrs["order"] = np.int64(order)
    if meta.get("action_scale") is not None:
        grp.attrs["action_scale"] = np.asarray(meta["action_scale"], dtype=np.float64)
    extra = {k: v for k, v in meta.items() if k not in _STORED_META and k not in _OPTIONAL_META}
    if extra:
        grp.attrs["extra"] = json.dumps(_to_jsonable(extra), sort_keys=True)


def _write_data_attrs(data: h5py.Group, total: int, env_args: dict, scale: np.ndarray | None) -> None:
    data.attrs["total"] = np.int64(total)
    data.attrs["env_args"] = json.dumps(env_args, sort_keys=True)
    data.attrs["layout_version"] = np.int64(LAYOUT_VERSION)
    if scale is not None:
        data.attrs["action_scale"] = np.asarray(scale, dtype=np.float64)


def _write_masks(fh: h5py.File, keys: list[str], valid: set[str], durations: np.ndarray) -> None:
    grp = fh.create_group("mask")
    grp.create_dataset("train", data=np.array([k for k in keys if k not in valid], dtype="S"))
    grp.create_dataset("valid", data=np.array([k for k in keys if k in valid], dtype="S"))
    quartiles = duration_quartiles(durations)
    bins = quartile_bin(durations, quartiles)
    for i, name in enumerate(QUALITY_MASKS):
        grp.create_dataset(name, data=np.array([k for k, b in zip(keys, bins) if b == i], dtype="S"))
    grp.attrs["duration_quartiles_s"] = quartiles


def _draw_valid(
    new_keys: list[str], old_valid: set[str], fraction: float, seed: int, first: int, n_total: int | None = None
) -> set[str]:
    """Validation keys: ``old_valid`` plus enough of ``new_keys`` to reach ``fraction`` of ``n_total``."""
    n_total = len(new_keys) if n_total is None else n_total
    target = round(fraction * n_total)
    if fraction > 0 and n_total >= 2:
        target = max(target, 1)
    k = int(np.clip(target - len(old_valid), 0, len(new_keys)))
    rng = np.random.default_rng([seed, first])
    picked = rng.choice(len(new_keys), size=k, replace=False) if k else []
    return set(old_valid) | {new_keys[i] for i in picked}


def _check_env_args(env_args: Any, where: str) -> dict:
    if not isinstance(env_args, dict):
        raise DatasetError(f"{where}: expected a dict {{env_name, type, env_kwargs}}, got {type(env_args).__name__}")
    missing = [k for k in ("env_name", "type", "env_kwargs") if k not in env_args]
    if missing:
        raise DatasetError(f"{where}: missing keys {missing} (robomimic env metadata), found {sorted(env_args)}")
    if not isinstance(env_args["env_name"], str) or not isinstance(env_args["env_kwargs"], dict):
        raise DatasetError(f"{where}: expected env_name a str and env_kwargs a dict, got {env_args}")
    return env_args


def _key_index(key: str) -> int:
    return int(_DEMO_KEY.match(key).group(1))


def _as_str(value: Any) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def _as_numpy(value: Any, dtype: type) -> np.ndarray:
    if hasattr(value, "detach"):  # torch tensor, possibly on a GPU
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=dtype)


def _to_jsonable(obj: Any) -> Any:
    """Plain JSON types from dicts, dataclasses, numpy / torch values (a round trip through json)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        obj = dataclasses.asdict(obj)

    def default(o: Any) -> Any:
        if hasattr(o, "detach"):
            o = o.detach().cpu().numpy()
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        if dataclasses.is_dataclass(o) and not isinstance(o, type):
            return dataclasses.asdict(o)
        if isinstance(o, Mapping):
            return dict(o)
        if isinstance(o, (Sequence, set)) and not isinstance(o, (str, bytes)):
            return list(o)
        raise DatasetError(f"metadata value of type {type(o).__name__} is not JSON-serialisable: {o!r}")

    return json.loads(json.dumps(obj, default=default))
