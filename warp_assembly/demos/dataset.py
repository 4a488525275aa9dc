"""HDF5 demonstration datasets in robomimic's layout (thesis sections 3.2.3, 5.1.1 and 5.1.6).

One file holds every demonstration ``xi`` of a task as a sequence of 100 Hz frames
``(x_t, x_dot_t, f_h_t)`` (eq. 3.8). Layout (robomimic's, so its loaders and tools read it)::

    data                      attrs: total (frames in all demos), env_args (JSON, robomimic style)
    data/demo_<i>             attrs: num_samples, task, start_pose, operator, sim_params, seed,
                                     duration_s, success, order (+ extra, JSON, if any)
    data/demo_<i>/obs/x       (T, 7) float32  pose of A in O, [x, y, z, qw, qx, qy, qz]   [m]
    data/demo_<i>/obs/x_dot   (T, 6) float32  twist of A in O, [v, omega]                [m/s, rad/s]
    data/demo_<i>/obs/f_h     (T, 6) float32  wrench applied in A_o, [f, tau]            [N, N m]
    data/demo_<i>/obs/t       (T,)   float64  time of each frame since the demo began   [s]
    data/demo_<i>/actions     (T, 6) float32  = obs/f_h (robomimic's action key)
    data/demo_<i>/rewards     (T,)   float32  1 on the last frame of a successful demo, else 0
    data/demo_<i>/dones       (T,)   uint8    1 on the last frame
    mask/train, mask/valid    byte strings of demo keys (robomimic filter keys)
    mask/q0_q1 ... q3_inf     demos by duration quartile (section 5.1.6); mask.attrs duration_quartiles_s

Frame ``t`` holds the state ``x_t`` *before* the step and the wrench ``f_h_t`` applied during
``[t, t + dt)``, so re-simulating ``f_h`` from ``x[0]`` reproduces ``x[1:]``; the last frame is the
final state and its ``f_h`` is zero. ``t`` is float64 because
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

OBS_DIMS = {"x": 7, "x_dot": 6, "f_h": 6}
QUALITY_MASKS = ("q0_q1", "q1_q2", "q2_q3", "q3_inf")
REQUIRED_META = ("task", "start_pose", "seed", "success")
ENV_TYPE = "warp_assembly"
# Far above any teach-device bound (thesis: 34 N / 3.4 N m): catches wrong units (mN, N mm), not style.
F_H_SANITY_LIMIT = 1.0e4
# float32 storage keeps unit quaternions to ~1e-7; anything worse is not a unit quaternion.
QUAT_NORM_TOL = 1.0e-3

_DEMO_KEY = re.compile(r"^demo_(\d+)$")
_STORED_META = ("task", "start_pose", "operator", "sim_params", "seed", "duration_s", "success", "order")


class DatasetError(ValueError):
    """A dataset file or a demonstration does not have the expected layout, shape, dtype or units."""


@dataclass
class Demo:
    """One demonstration ``xi``: ``T`` frames at the simulator's frame rate (100 Hz).

    Attributes:
        x: ``(T, 7)`` pose of A in O, ``[x, y, z, qw, qx, qy, qz]`` [m].
        x_dot: ``(T, 6)`` twist of A in O, ``[v, omega]`` [m/s, rad/s].
        f_h: ``(T, 6)`` wrench ``f^h`` applied in A_o during the step after frame ``t`` [N, N m].
        t: ``(T,)`` time of each frame since the demonstration began [s].
        meta: ``task`` (str), ``start_pose`` ``(7,)``, ``seed`` (int), ``success`` (bool) are
            required to write; optional ``operator`` and ``sim_params`` (JSON-serialisable dicts),
            ``duration_s`` (default ``t[-1] - t[0]``); any other key is kept as JSON in ``extra``.
            Loading adds ``order``, the demo's index in order of creation.
    """

    x: np.ndarray
    x_dot: np.ndarray
    f_h: np.ndarray
    t: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def num_samples(self) -> int:
        """Number of frames ``T``."""
        return int(np.shape(self.t)[0])


@dataclass
class DemoDataset:
    """Demonstrations loaded from one file.

    Attributes:
        demos: the loaded demonstrations, in order of creation.
        env_args: ``{"env_name": task, "type": ..., "env_kwargs": {...}}`` (robomimic's env metadata).
        masks: every filter key of the file, name -> demo keys.
        keys: the demo keys of ``demos`` (``"demo_<i>"``), same order.
    """

    demos: list[Demo]
    env_args: dict
    masks: dict[str, list[str]]
    keys: list[str]

    def __len__(self) -> int:
        return len(self.demos)

    def durations(self) -> np.ndarray:
        """``(N,)`` durations of the demonstrations [s]."""
        return np.array([d.meta["duration_s"] for d in self.demos], dtype=np.float64)


def make_env_args(task: str, sim_params: Mapping[str, Any] | Any) -> dict:
    """robomimic-style env metadata for a task simulated with ``sim_params`` (a dict or dataclass)."""
    return {"env_name": str(task), "type": ENV_TYPE, "env_kwargs": _to_jsonable(sim_params)}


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
    """Write demonstrations to an HDF5 file atomically, appending to it by default.

    With ``append`` and an existing file, that file is validated, its demos are copied first and the new
    ones get the next keys; its ``env_args`` must equal ``env_args``. Masks are recomputed over all demos:
    ``train``/``valid`` keep every earlier assignment and draw the new demos' so that about
    ``valid_fraction`` of all demos are in ``valid`` (at least one once there are two demos), with a
    generator derived from ``seed`` and the first new key; duration-quartile masks are recomputed.

    Raises:
        DatasetError: a demo with wrong shapes, dtypes, non-finite values or missing metadata; an
            existing file that is corrupt or holds another environment.
    """
    path = Path(path)
    if not 0.0 <= valid_fraction < 1.0:
        raise DatasetError(f"valid_fraction must be in [0, 1), got {valid_fraction}")
    env_args = _check_env_args(_to_jsonable(env_args), "env_args")
    checked = [_check_demo(d, f"demos[{i}]", env_args) for i, d in enumerate(demos)]

    old_keys: list[str] = []
    old_valid: set[str] = set()
    old_durations: list[float] = []
    if append and path.exists():
        old = load_demos(path)
        if old.env_args != env_args:
            raise DatasetError(
                f"{path}: cannot append, its env_args {old.env_args} differ from the new {env_args}"
            )
        old_keys = old.keys
        old_durations = [d.meta["duration_s"] for d in old.demos]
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
    durations = np.array(old_durations + [d.meta["duration_s"] for d in checked])

    def write(tmp: str) -> None:
        with h5py.File(tmp, "w") as dst:
            data = dst.create_group("data")
            total = 0
            if old_keys:
                with h5py.File(path, "r") as src:
                    for key in old_keys:
                        src.copy(src["data"][key], data, name=key)
                        total += int(src["data"][key].attrs["num_samples"])
            for key, demo in zip(new_keys, checked):
                _write_demo_group(data, key, demo, order=_key_index(key))
                total += demo.num_samples
            data.attrs["total"] = np.int64(total)
            data.attrs["env_args"] = json.dumps(env_args, sort_keys=True)
            _write_masks(dst, keys, valid, durations)

    atomic_write(path, write)


def load_demos(path: str | os.PathLike, mask: str | None = None) -> DemoDataset:
    """Load and validate a dataset, all of it or the demos of filter key ``mask`` (e.g. ``"train"``).

    Checks the robomimic layout, shapes, dtypes (float32 observations, float64 ``t``), finite values,
    unit quaternions, ``|f_h| <= F_H_SANITY_LIMIT``, increasing ``t``, ``actions == f_h`` and the
    ``num_samples``/``total`` counts.

    Raises:
        DatasetError: the file is missing, not HDF5, truncated, foreign or inconsistent; the message
            says what was expected and what was found.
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


def _read(fh: h5py.File, path: Path, mask: str | None) -> DemoDataset:
    if not isinstance(fh.get("data"), h5py.Group):
        raise DatasetError(
            f"{path}: expected a group 'data' (robomimic layout), found top-level entries {sorted(fh.keys())}"
        )
    data = fh["data"]
    for attr in ("total", "env_args"):
        if attr not in data.attrs:
            raise DatasetError(f"{path}: expected attribute data.attrs[{attr!r}], found {sorted(data.attrs)}")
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

    demos = [_read_demo(data[k], f"{path}: data/{k}") for k in keys]
    total = sum(int(data[k].attrs.get("num_samples", -1)) for k in all_keys)
    if int(data.attrs["total"]) != total:
        raise DatasetError(f"{path}: data.attrs['total'] = {int(data.attrs['total'])}, but the demos hold {total} frames")
    return DemoDataset(demos=demos, env_args=env_args, masks=masks, keys=keys)


def _read_demo(grp: h5py.Group, where: str) -> Demo:
    if "obs" not in grp or "actions" not in grp:
        raise DatasetError(f"{where}: expected 'obs' and 'actions', found {sorted(grp.keys())}")
    obs = grp["obs"]
    missing = [k for k in (*OBS_DIMS, "t") if k not in obs]
    if missing:
        raise DatasetError(f"{where}/obs: missing {missing}, found {sorted(obs.keys())}")
    arrays = {k: obs[k][()] for k in (*OBS_DIMS, "t")}
    for k in OBS_DIMS:
        if arrays[k].dtype != np.float32:
            raise DatasetError(f"{where}/obs/{k}: expected dtype float32, found {arrays[k].dtype}")
    if arrays["t"].dtype != np.float64:
        raise DatasetError(f"{where}/obs/t: expected dtype float64, found {arrays['t'].dtype}")
    _check_arrays(arrays["x"], arrays["x_dot"], arrays["f_h"], arrays["t"], where)
    actions = grp["actions"][()]
    if actions.shape != arrays["f_h"].shape or not np.array_equal(actions, arrays["f_h"]):
        raise DatasetError(f"{where}/actions: expected a copy of obs/f_h {arrays['f_h'].shape}, found {actions.shape} differing")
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
    if "extra" in grp.attrs:
        meta.update(json.loads(_as_str(grp.attrs["extra"])))
    return Demo(x=arrays["x"], x_dot=arrays["x_dot"], f_h=arrays["f_h"], t=arrays["t"], meta=meta)


def _check_arrays(x: np.ndarray, x_dot: np.ndarray, f_h: np.ndarray, t: np.ndarray, where: str) -> None:
    if t.ndim != 1 or t.shape[0] < 1:
        raise DatasetError(f"{where}: expected t of shape (T,) with T >= 1, got {t.shape}")
    n = t.shape[0]
    for name, arr in (("x", x), ("x_dot", x_dot), ("f_h", f_h)):
        if arr.shape != (n, OBS_DIMS[name]):
            raise DatasetError(f"{where}: expected {name} of shape ({n}, {OBS_DIMS[name]}), got {arr.shape}")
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


def _check_demo(demo: Demo, where: str, env_args: dict) -> Demo:
    if not isinstance(demo, Demo):
        raise DatasetError(f"{where}: expected a Demo, got {type(demo).__name__}")
    x, x_dot, f_h = (_as_numpy(getattr(demo, k), np.float32) for k in OBS_DIMS)
    t = _as_numpy(demo.t, np.float64)
    _check_arrays(x, x_dot, f_h, t, where)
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
    meta.pop("order", None)  # assigned by the writer: the index in order of creation
    return Demo(x=x, x_dot=x_dot, f_h=f_h, t=t, meta=meta)


def _write_demo_group(data: h5py.Group, key: str, demo: Demo, order: int) -> None:
    grp = data.create_group(key)
    obs = grp.create_group("obs")
    for k in OBS_DIMS:
        obs.create_dataset(k, data=getattr(demo, k))
    obs.create_dataset("t", data=demo.t)
    grp.create_dataset("actions", data=demo.f_h)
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
    extra = {k: v for k, v in meta.items() if k not in _STORED_META}
    if extra:
        grp.attrs["extra"] = json.dumps(_to_jsonable(extra), sort_keys=True)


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
