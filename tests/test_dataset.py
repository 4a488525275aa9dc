"""HDF5 datasets: round trip, robomimic layout, append, atomic write, corrupt files."""

import json
import os
import shutil

import h5py
import numpy as np
import pytest
import torch

from warp_assembly.demos import dataset as dsmod
from warp_assembly.demos.dataset import (
    QUALITY_MASKS,
    DatasetError,
    Demo,
    duration_quartiles,
    load_demos,
    make_env_args,
    write_demos,
)

ENV = make_env_args("toy_brick", {"dt": 0.01, "d_lin": 100.0, "mu": 0.6})


def make_demo(T: int, seed: int, task: str = "toy_brick") -> Demo:
    rng = np.random.default_rng(seed)
    x = np.zeros((T, 7))
    x[:, 0] = np.linspace(0.03, 0.0, T) + 1e-4 * rng.standard_normal(T)
    angle = 0.1 * rng.standard_normal(T)
    x[:, 3], x[:, 6] = np.cos(angle / 2), np.sin(angle / 2)
    return Demo(
        x=x,
        x_dot=rng.standard_normal((T, 6)),
        f_h=rng.uniform(-34, 34, (T, 6)),
        t=np.arange(T) * 0.01,
        meta={
            "task": task,
            "start_pose": x[0].copy(),
            "seed": seed,
            "success": True,
            "operator": {"force_scale": float(rng.uniform(0.5, 1.0)), "wiggle_hz": 2.0},
            "note": f"trial {seed}",
        },
    )


@pytest.fixture
def path(tmp_path):
    return tmp_path / "demos.hdf5"


def test_round_trip_preserves_frames_and_metadata(path):
    demos = [make_demo(20 + 3 * i, i) for i in range(6)]
    write_demos(path, demos, ENV)
    ds = load_demos(path)
    assert ds.keys == [f"demo_{i}" for i in range(6)]
    assert ds.env_args == ENV
    for i, (a, b) in enumerate(zip(demos, ds.demos)):
        for k in ("x", "x_dot", "f_h"):
            np.testing.assert_array_equal(getattr(b, k), getattr(a, k).astype(np.float32))
            assert getattr(b, k).dtype == np.float32
        np.testing.assert_array_equal(b.t, a.t)
        assert b.t.dtype == np.float64
        np.testing.assert_array_equal(b.meta["start_pose"], a.meta["start_pose"])
        assert b.meta["operator"] == a.meta["operator"]
        assert b.meta["sim_params"] == ENV["env_kwargs"]  # default: the env's parameters
        assert b.meta["note"] == f"trial {i}"  # unknown keys survive as JSON
        assert b.meta["seed"] == i and b.meta["success"] is True and b.meta["order"] == i
        assert b.meta["duration_s"] == pytest.approx(a.t[-1] - a.t[0])
    np.testing.assert_allclose(ds.durations(), [d.t[-1] for d in demos])


def test_torch_tensors_are_accepted(path):
    d = make_demo(10, 0)
    d = Demo(x=torch.tensor(d.x), x_dot=torch.tensor(d.x_dot), f_h=torch.tensor(d.f_h), t=torch.tensor(d.t), meta=d.meta)
    write_demos(path, [d], ENV)
    np.testing.assert_allclose(load_demos(path).demos[0].x, d.x.numpy(), atol=1e-7)


def test_robomimic_layout(path):
    """Read the file the way robomimic's SequenceDataset / file_utils do, with bare h5py."""
    write_demos(path, [make_demo(15 + i, i) for i in range(10)], ENV, valid_fraction=0.2)
    with h5py.File(path, "r") as f:
        env_meta = json.loads(f["data"].attrs["env_args"])  # FileUtils.get_env_metadata_from_dataset
        assert set(env_meta) == {"env_name", "type", "env_kwargs"} and env_meta["env_name"] == "toy_brick"
        # SequenceDataset.load_demo_info: mask entries are bytes, demo keys sort by int(key[5:])
        for name in ("train", "valid", *QUALITY_MASKS):
            assert f[f"mask/{name}"].dtype.kind == "S"
        train = [e.decode("utf-8") for e in np.array(f["mask/train"][:])]
        valid = [e.decode("utf-8") for e in np.array(f["mask/valid"][:])]
        assert len(valid) == 2 and not set(train) & set(valid)
        assert sorted(train + valid, key=lambda k: int(k[5:])) == [f"demo_{i}" for i in range(10)]
        total = 0
        for ep in f["data"].keys():
            n = f[f"data/{ep}"].attrs["num_samples"]
            total += n
            assert f[f"data/{ep}/actions"].shape == (n, 6)  # get_shape_metadata_from_dataset: ac_dim
            assert set(f[f"data/{ep}/obs"]) == {"x", "x_dot", "f_h_prev", "t"}
            for k, dim in (("x", 7), ("x_dot", 6), ("f_h_prev", 6)):
                assert f[f"data/{ep}/obs/{k}"].shape == (n, dim)
            assert f[f"data/{ep}/obs/t"].shape == (n,)
            # the observation holds the wrench applied before the frame, the action the one applied from it on
            actions = f[f"data/{ep}/actions"][()]
            np.testing.assert_array_equal(f[f"data/{ep}/obs/f_h_prev"][1:], actions[:-1])
            np.testing.assert_array_equal(f[f"data/{ep}/obs/f_h_prev"][0], 0.0)
            for k in ("rewards", "dones"):  # robomimic's default dataset_keys
                assert f[f"data/{ep}/{k}"].shape == (n,)
            assert f[f"data/{ep}/dones"][-1] == 1 and f[f"data/{ep}/dones"][()].sum() == 1
        assert f["data"].attrs["total"] == total
        assert f["data"].attrs["layout_version"] == dsmod.LAYOUT_VERSION == 2


def test_quality_masks_partition_by_duration_quartile(path):
    rng = np.random.default_rng(3)
    lengths = rng.integers(10, 80, size=17)
    write_demos(path, [make_demo(int(n), i) for i, n in enumerate(lengths)], ENV)
    ds = load_demos(path)
    dur = dict(zip(ds.keys, ds.durations()))
    q = duration_quartiles(ds.durations())
    with h5py.File(path, "r") as f:
        np.testing.assert_allclose(f["mask"].attrs["duration_quartiles_s"], q)
    parts = [set(ds.masks[m]) for m in QUALITY_MASKS]
    assert set().union(*parts) == set(ds.keys) and sum(map(len, parts)) == len(ds.keys)
    edges = [-np.inf, *q, np.inf]
    for i, part in enumerate(parts):
        for k in part:
            assert edges[i] < dur[k] <= edges[i + 1]
    sub = load_demos(path, mask="q0_q1")
    assert sub.keys == sorted(ds.masks["q0_q1"], key=lambda k: int(k[5:]))
    assert all(d.meta["duration_s"] <= q[0] for d in sub.demos)


def test_append_across_runs_keeps_old_demos_and_split(path):
    first = [make_demo(12 + i, i) for i in range(10)]
    write_demos(path, first, ENV, seed=7)
    before = load_demos(path)
    write_demos(path, [make_demo(30 + i, 100 + i) for i in range(10)], ENV, seed=7)
    after = load_demos(path)
    assert after.keys == [f"demo_{i}" for i in range(20)]
    assert [d.meta["order"] for d in after.demos] == list(range(20))
    for a, b in zip(before.demos, after.demos[:10]):
        np.testing.assert_array_equal(a.x, b.x)
        assert a.meta == {**b.meta, "start_pose": a.meta["start_pose"]}
    old = set(before.keys)
    assert set(after.masks["valid"]) & old == set(before.masks["valid"])  # earlier assignment is stable
    assert len(after.masks["valid"]) == 2
    with h5py.File(path, "r") as f:
        assert f["data"].attrs["total"] == sum(d.num_samples for d in after.demos)


def test_split_is_deterministic_from_seed(tmp_path):
    demos = [make_demo(10, i) for i in range(30)]
    valid = []
    for name, seed in (("a", 1), ("b", 1), ("c", 2)):
        write_demos(tmp_path / f"{name}.h5", demos, ENV, seed=seed, valid_fraction=0.3)
        valid.append(load_demos(tmp_path / f"{name}.h5").masks["valid"])
    assert valid[0] == valid[1] and len(valid[0]) == 9
    assert valid[0] != valid[2]


def test_overwrite_and_env_mismatch(path):
    write_demos(path, [make_demo(10, i) for i in range(3)], ENV)
    write_demos(path, [make_demo(10, 9)], ENV, append=False)
    assert load_demos(path).keys == ["demo_0"]
    other = make_env_args("toy_brick", {"dt": 0.02})
    with pytest.raises(DatasetError, match="env_args"):
        write_demos(path, [make_demo(10, 1)], other)
    assert load_demos(path).keys == ["demo_0"]


def _boom(*args, **kwargs):
    raise RuntimeError("killed mid-write")


def test_crash_mid_write_leaves_old_file_intact(path, monkeypatch):
    write_demos(path, [make_demo(10, i) for i in range(4)], ENV)
    raw = path.read_bytes()
    real = dsmod._write_demo_group
    calls = []

    def dies_on_second(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            _boom()
        real(*args, **kwargs)

    monkeypatch.setattr(dsmod, "_write_demo_group", dies_on_second)
    with pytest.raises(RuntimeError, match="killed"):
        write_demos(path, [make_demo(10, 10 + i) for i in range(3)], ENV)
    assert len(calls) == 2  # the crash happened after the old demos were copied and one new was written
    assert path.read_bytes() == raw
    assert load_demos(path).keys == [f"demo_{i}" for i in range(4)]
    assert os.listdir(path.parent) == [path.name]  # no temporary file left behind


def test_crash_on_first_write_creates_nothing(path, monkeypatch):
    monkeypatch.setattr(dsmod, "_write_masks", _boom)
    with pytest.raises(RuntimeError):
        write_demos(path, [make_demo(10, 0)], ENV)
    assert not path.exists() and os.listdir(path.parent) == []


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: setattr(d, "x", d.x[:, :6]), r"shape \(10, 7\)"),
        (lambda d: d.f_h.__setitem__((3, 2), np.nan), "non-finite.*frame 3"),
        (lambda d: d.x.__setitem__((0, 3), 2.0), "unit quaternion"),
        (lambda d: d.f_h.__setitem__((0, 0), 3.4e4), "sanity limit"),
        (lambda d: d.meta.pop("seed"), "required keys"),
        (lambda d: d.meta.__setitem__("task", "other"), "env_name"),
        (lambda d: setattr(d, "t", d.t[::-1].copy()), "increasing"),
    ],
)
def test_writer_rejects_bad_demos(path, change, message):
    demo = make_demo(10, 0)
    change(demo)
    with pytest.raises(DatasetError, match=message):
        write_demos(path, [demo], ENV)
    assert not path.exists()


def _edit(path, fn):
    with h5py.File(path, "a") as f:
        fn(f)


def _replace(f, name, value):
    del f[name]
    f[name] = value


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda f: _replace(f, "data/demo_1/obs/x", np.zeros((12, 6), np.float32)), r"x of shape \(12, 7\)"),
        (lambda f: _replace(f, "data/demo_1/obs/x_dot", np.zeros((12, 6), np.float64)), "float32"),
        (lambda f: _replace(f, "data/demo_1/obs/t", np.arange(12, dtype=np.float32)), "float64"),
        (lambda f: _replace(f, "data/demo_1/actions", np.full((12, 6), np.nan, np.float32)), "non-finite"),
        (lambda f: _replace(f, "data/demo_1/actions", np.full((12, 6), 1e6, np.float32)), "sanity"),
        (lambda f: _replace(f, "data/demo_1/actions", np.zeros((12, 6), np.float64)), "actions: expected dtype float32"),
        (lambda f: _replace(f, "data/demo_1/actions", np.zeros((12, 6), np.float32)), "shifted by one frame"),
        (lambda f: f["data/demo_1/obs"].__setitem__("f_h", f["data/demo_1/actions"][()]), "no obs/f_h"),
        (lambda f: f["data"].attrs.__setitem__("layout_version", 3), "layout_version.*reads layouts"),
        (lambda f: f["data/demo_1"].attrs.__setitem__("num_samples", 5), "num_samples"),
        (lambda f: f["data"].attrs.__setitem__("total", 1), "total"),
        (lambda f: f["data"].attrs.__setitem__("env_args", "{not json"), "not JSON"),
        (lambda f: f["data"].attrs.__setitem__("env_args", json.dumps({"env_name": "x"})), "missing keys"),
        (lambda f: f["data"].attrs.__delitem__("env_args"), "env_args"),
        (lambda f: f["data"].create_group("episode_3"), "demo_<i>"),
        (lambda f: f.__delitem__("data/demo_1/obs/x_dot"), "missing.*x_dot"),
        (lambda f: _replace(f, "mask/valid", np.array([b"demo_99"])), "demo_99"),
        (lambda f: f["data/demo_0"].attrs.__delitem__("start_pose"), "start_pose"),
    ],
)
def test_loader_rejects_inconsistent_files(path, edit, message):
    write_demos(path, [make_demo(10, 0), make_demo(12, 1)], ENV)
    _edit(path, edit)
    with pytest.raises(DatasetError, match=message):
        load_demos(path)


def test_loader_rejects_foreign_truncated_and_missing_files(tmp_path, path):
    with pytest.raises(DatasetError, match="no such"):
        load_demos(tmp_path / "nope.h5")
    (tmp_path / "text.h5").write_text("definitely not hdf5")
    with pytest.raises(DatasetError, match="not a readable HDF5"):
        load_demos(tmp_path / "text.h5")
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f["images"] = np.zeros((3, 4))
    with pytest.raises(DatasetError, match="expected a group 'data'.*images"):
        load_demos(tmp_path / "foreign.h5")
    write_demos(path, [make_demo(400, i) for i in range(3)], ENV)
    raw = path.read_bytes()
    (tmp_path / "trunc.h5").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(DatasetError):
        load_demos(tmp_path / "trunc.h5")
    # appending to a corrupt file must refuse rather than silently replace it
    shutil.copy(tmp_path / "trunc.h5", tmp_path / "trunc2.h5")
    with pytest.raises(DatasetError):
        write_demos(tmp_path / "trunc2.h5", [make_demo(10, 0)], ENV)
    assert (tmp_path / "trunc2.h5").read_bytes() == raw[: len(raw) // 2]


def test_unknown_mask_is_an_error(path):
    write_demos(path, [make_demo(10, 0), make_demo(10, 1)], ENV)
    with pytest.raises(DatasetError, match="mask/best.*train"):
        load_demos(path, mask="best")
