"""Datasets robomimic can train on: no observation is the action, normalised actions, the export at a skill's
stride, and files of the old layout (warp_assembly/demos/dataset.py, docs/datasets.md)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from warp_assembly.demos import RecordConfig, record_demos
from warp_assembly.demos.dataset import (
    LAYOUT_VERSION,
    DatasetError,
    Demo,
    action_scale_from_limits,
    denormalise_actions,
    export_robomimic,
    load_demos,
    make_env_args,
    normalise_actions,
    write_demos,
)
from warp_assembly.tasks.library import make_task

ROOT = Path(__file__).resolve().parents[1]
ENV = make_env_args("toy_brick", {"dt": 0.01})
SCALE = action_scale_from_limits(34.0, 3.4)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A small dataset recorded by the human-like demonstrators, as scripts/record_demos.py writes it."""
    task = make_task("toy_brick")
    demos, _ = record_demos(task, RecordConfig(num_demos=3, num_worlds=4, num_operators=3, max_duration_s=30.0,
                                               seed=2, progress=False))
    path = tmp_path_factory.mktemp("rec") / "demos.hdf5"
    write_demos(path, demos, make_env_args(task.name, task.sim_params.to_dict()))
    return path, task


def _demo(T: int, seed: int, initial=None) -> Demo:
    """A demo whose wrench stays within the toy brick's device bounds (34 N, 3.4 N m) and ends at zero."""
    rng = np.random.default_rng(seed)
    x = np.zeros((T, 7), np.float32)
    x[:, 0] = np.linspace(0.03, 0.0, T)
    x[:, 3] = 1.0
    f = (rng.uniform(-1, 1, (T, 6)) * SCALE).astype(np.float32)
    f[-1] = 0
    return Demo(x=x, x_dot=rng.standard_normal((T, 6)).astype(np.float32), f_h=f, t=np.arange(T) * 0.01,
                meta={"task": "toy_brick", "start_pose": x[0], "seed": seed, "success": True,
                      "action_scale": SCALE, "trial": seed}, f_h_initial=initial)


def _to_layout_1(path) -> None:
    """Rewrite a file as the writer before layout 2 wrote it (checked once against that code: the same datasets,
    dtypes and attributes): no layout_version, and the action stored again as the observation obs/f_h."""
    with h5py.File(path, "a") as f:
        del f["data"].attrs["layout_version"]
        for key in f["data"]:
            grp = f["data"][key]
            del grp["obs/f_h_prev"]
            grp["obs/f_h"] = grp["actions"][()]


def test_recorded_file_observes_the_wrench_before_the_frame_and_never_the_action(recorded):
    path, task = recorded
    with h5py.File(path, "r") as f:
        assert f["data"].attrs["layout_version"] == LAYOUT_VERSION
        scale = np.array([task.force_limit] * 3 + [task.torque_limit] * 3)
        np.testing.assert_allclose(f["data"].attrs["action_scale"], scale, rtol=1e-7)
        for key in f["data"]:
            grp = f[f"data/{key}"]
            actions = grp["actions"][()]
            assert actions.shape[0] > 100 and np.abs(actions).max() > 1.0  # a real, pushing demonstration
            for name, obs in grp["obs"].items():
                assert obs.shape != actions.shape or not np.array_equal(obs[()], actions), f"obs/{name} is the action"
            prev = grp["obs/f_h_prev"][()]
            np.testing.assert_array_equal(prev[0], 0.0)  # the recorder starts every trial at rest
            np.testing.assert_array_equal(prev[1:], actions[:-1])
            np.testing.assert_array_equal(actions[-1], 0.0)
    demos = load_demos(path).demos
    for d in demos:
        np.testing.assert_array_equal(d.f_h_prev[1:], d.f_h[:-1])
        assert d.f_h_initial is None


def test_normalised_actions_lie_in_the_unit_box_and_round_trip(recorded):
    path, _ = recorded
    ds = load_demos(path)
    for d in ds.demos:
        a = normalise_actions(d.f_h, ds.action_scale)
        assert a.dtype == np.float32 and np.abs(a).max() <= 1.0
        assert np.abs(a).max() > 0.1  # the scale is the device bound, not something far larger
        np.testing.assert_allclose(denormalise_actions(a, ds.action_scale), d.f_h, rtol=0, atol=1e-6 * 34.0)
    with pytest.raises(DatasetError, match="axis 4"):
        normalise_actions(np.array([[0, 0, 0, 0, 3.5, 0]]), SCALE)
    with pytest.raises(DatasetError, match="six positive"):
        normalise_actions(np.zeros((2, 6)), [34.0, 34.0, 34.0, 3.4, 3.4, 0.0])


def test_writer_refuses_a_wrench_beyond_its_action_scale(tmp_path):
    demo = _demo(10, 0)
    demo.f_h[4, 1] = 34.5
    with pytest.raises(DatasetError, match="axis 1.*beyond its action_scale"):
        write_demos(tmp_path / "d.h5", [demo], ENV)
    assert not (tmp_path / "d.h5").exists()


def test_initial_wrench_and_action_scale_round_trip(tmp_path):
    initial = np.array([1, -2, 3, 0.1, 0, -0.2], np.float32)
    demos = [_demo(12, 0, initial), _demo(9, 1)]
    write_demos(tmp_path / "d.h5", demos, ENV)
    ds = load_demos(tmp_path / "d.h5")
    np.testing.assert_array_equal(ds.demos[0].f_h_initial, initial)
    np.testing.assert_array_equal(ds.demos[0].f_h_prev[0], initial)
    assert ds.demos[1].f_h_initial is None
    np.testing.assert_array_equal(ds.action_scale, SCALE)
    np.testing.assert_array_equal(ds.demos[1].meta["action_scale"], SCALE)
    # a demo without a scale: the file no longer has a common one
    bare = _demo(8, 2)
    bare.meta.pop("action_scale")
    write_demos(tmp_path / "d.h5", [bare], ENV)
    ds = load_demos(tmp_path / "d.h5")
    assert ds.action_scale is None and "action_scale" not in ds.demos[2].meta
    np.testing.assert_array_equal(ds.demos[0].meta["action_scale"], SCALE)


def test_layout_1_files_still_read_and_appending_upgrades_them(tmp_path):
    path = tmp_path / "old.h5"
    demos = [_demo(10 + i, i) for i in range(4)]
    for d in demos:
        d.meta.pop("action_scale")  # layout-1 writers had none
    write_demos(path, demos, ENV)
    _to_layout_1(path)
    old = load_demos(path)
    assert old.layout_version == 1 and old.action_scale is None
    for a, b in zip(demos, old.demos):
        np.testing.assert_array_equal(b.f_h, a.f_h)
        np.testing.assert_array_equal(b.f_h_prev[1:], a.f_h[:-1])
    with h5py.File(path, "a") as f:  # layout 1 still checks its own pairing
        f["data/demo_2/actions"][3, 0] += 1.0
    with pytest.raises(DatasetError, match="copy of obs/f_h"):
        load_demos(path)
    with h5py.File(path, "a") as f:
        f["data/demo_2/actions"][3, 0] -= 1.0
    write_demos(path, [_demo(15, 9)], ENV)
    new = load_demos(path)
    assert new.layout_version == 2 and new.keys == [f"demo_{i}" for i in range(5)]
    assert set(old.masks["valid"]) <= set(new.masks["valid"])  # the earlier split is kept
    for a, b in zip(old.demos, new.demos):
        for name in ("x", "x_dot", "f_h", "t"):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
        assert {**b.meta, "start_pose": 0} == {**a.meta, "start_pose": 0}
    with h5py.File(path, "r") as f:
        assert "f_h" not in f["data/demo_0/obs"]


@pytest.mark.parametrize("version", [0, 3, 2.5])
def test_unknown_layout_versions_are_refused(tmp_path, version):
    write_demos(tmp_path / "d.h5", [_demo(10, 0)], ENV)
    with h5py.File(tmp_path / "d.h5", "a") as f:
        f["data"].attrs["layout_version"] = version
    with pytest.raises(DatasetError, match=r"layout_version.*reads layouts \[1, 2\]"):
        load_demos(tmp_path / "d.h5")


@pytest.mark.parametrize("normalise", [True, False])
@pytest.mark.parametrize("all_phases", [False, True])
def test_export_at_the_skill_stride(tmp_path, normalise, all_phases):
    initial = np.array([2, 0, 0, 0, 0, 0.1], np.float32)
    demos = [_demo(23, 0, initial), _demo(31, 1), _demo(2, 2), _demo(17, 3)]
    write_demos(tmp_path / "src.h5", demos, ENV, valid_fraction=0.25, seed=1)
    src = load_demos(tmp_path / "src.h5")
    stride = 4
    summary = export_robomimic(tmp_path / "src.h5", tmp_path / "rm.h5", stride, normalise=normalise,
                               all_phases=all_phases)
    unit = SCALE if normalise else np.ones(6)
    expected = [(i, j) for i, d in enumerate(demos) for j in (range(stride) if all_phases else [0]) if j < d.num_samples]
    with h5py.File(tmp_path / "rm.h5", "r") as f:
        keys = sorted(f["data"], key=lambda k: int(k[5:]))
        assert keys == [f"demo_{n}" for n in range(len(expected))] and summary["demos"] == len(expected)
        settings = json.loads(f["data"].attrs["export"])
        assert settings["stride"] == stride and settings["normalised"] is normalise
        assert settings["step_s"] == pytest.approx(stride * 0.01)
        np.testing.assert_array_equal(f["data"].attrs["action_scale"], SCALE)
        total = 0
        for key, (i, j) in zip(keys, expected):
            d, grp = demos[i], f[f"data/{key}"]
            frames = np.arange(j, d.num_samples, stride)
            n = len(frames)
            assert grp.attrs["num_samples"] == n and n == -(-(d.num_samples - j) // stride)
            total += n
            np.testing.assert_array_equal(grp["obs/x"][()], d.x[frames])
            np.testing.assert_array_equal(grp["obs/x_dot"][()], d.x_dot[frames])
            np.testing.assert_array_equal(grp["obs/t"][()], d.t[frames])
            for name in ("x", "x_dot"):  # the previous step's state, the first step's own at k = 0
                np.testing.assert_array_equal(grp[f"obs/{name}_prev"][()], getattr(d, name)[np.r_[frames[0], frames[:-1]]])
            actions, prev = grp["actions"][()], grp["obs/f_h_prev"][()]
            assert actions.dtype == prev.dtype == np.float32 and "f_h" not in grp["obs"]
            for name, obs in grp["obs"].items():
                assert obs.shape != actions.shape or not np.array_equal(obs[()], actions), f"obs/{name} is the action"
            np.testing.assert_allclose(actions * unit, d.f_h[frames], rtol=1e-6, atol=1e-6)
            if normalise:
                assert np.abs(actions).max() <= 1.0
            # the wrench held before each step is the previous step's action, exactly
            np.testing.assert_array_equal(prev[1:], actions[:-1])
            before = d.f_h[j - 1] if j > 0 else (np.zeros(6) if d.f_h_initial is None else d.f_h_initial)
            np.testing.assert_allclose(prev[0] * unit, before, rtol=1e-6, atol=1e-6)
            extra = json.loads(grp.attrs["extra"])
            assert extra["source_demo"] == src.keys[i] and extra["phase"] == j and extra["trial"] == i
            assert grp["dones"][-1] == 1 and grp["dones"][()].sum() == 1
        assert f["data"].attrs["total"] == total == summary["frames"]
        # every phase of a source demo stays in its source's split
        source_valid = set(src.masks["valid"])
        valid = {k.decode() for k in f["mask/valid"][()]}
        train = {k.decode() for k in f["mask/train"][()]}
        assert valid and not valid & train and valid | train == set(keys)
        for key, (i, _) in zip(keys, expected):
            assert (key in valid) == (src.keys[i] in source_valid)
    with pytest.raises(DatasetError, match="robomimic export"):
        load_demos(tmp_path / "rm.h5")


def test_export_needs_a_scale_and_refuses_bad_settings(tmp_path):
    demos = [_demo(20, 0), _demo(20, 1)]
    for d in demos:
        d.meta.pop("action_scale")
    write_demos(tmp_path / "src.h5", demos, ENV)
    with pytest.raises(DatasetError, match="stores no action_scale"):
        export_robomimic(tmp_path / "src.h5", tmp_path / "rm.h5", 10)
    with pytest.raises(DatasetError, match="axis"):  # a scale below the recorded wrenches
        export_robomimic(tmp_path / "src.h5", tmp_path / "rm.h5", 10, action_scale=[1.0] * 6)
    with pytest.raises(DatasetError, match="stride"):
        export_robomimic(tmp_path / "src.h5", tmp_path / "rm.h5", 0, action_scale=SCALE)
    with pytest.raises(DatasetError, match="overwrite its source"):
        export_robomimic(tmp_path / "src.h5", tmp_path / "src.h5", 10, action_scale=SCALE)
    assert not (tmp_path / "rm.h5").exists()
    summary = export_robomimic(tmp_path / "src.h5", tmp_path / "rm.h5", 10, action_scale=SCALE)
    assert summary["demos"] == 2 and summary["frames"] == 4


def test_export_of_a_layout_1_file(tmp_path):
    write_demos(tmp_path / "src.h5", [_demo(25, 0), _demo(30, 1)], ENV)
    _to_layout_1(tmp_path / "src.h5")
    export_robomimic(tmp_path / "src.h5", tmp_path / "rm.h5", 5, action_scale=SCALE)
    with h5py.File(tmp_path / "rm.h5", "r") as f:
        assert json.loads(f["data"].attrs["export"])["source_layout_version"] == 1
        np.testing.assert_allclose(f["data/demo_1/actions"][()] * SCALE, _demo(30, 1).f_h[::5], rtol=1e-6, atol=1e-6)


def _documented_robomimic_config() -> dict:
    """The robomimic config of docs/datasets.md ("Training with robomimic"): its one JSON block."""
    text = (ROOT / "docs" / "datasets.md").read_text()
    return json.loads(text.split("```json\n", 1)[1].split("```", 1)[0])


def test_robomimic_reads_the_export_with_the_documented_config(recorded, tmp_path):
    """robomimic's own config system and loader, with the config docs/datasets.md gives (skipped without robomimic)."""
    rm_dataset = pytest.importorskip("robomimic.utils.dataset")
    obs_utils = pytest.importorskip("robomimic.utils.obs_utils")
    rm_config = pytest.importorskip("robomimic.config")
    doc = _documented_robomimic_config()
    cfg = rm_config.config_factory(doc["algo_name"])
    with cfg.values_unlocked():
        cfg.update(doc)  # a key robomimic does not know raises here
    path, _ = recorded
    shutil.copy(path, tmp_path / "demos.hdf5")
    out = tmp_path / "demos_rm.hdf5"
    export_robomimic(tmp_path / "demos.hdf5", out, 10, normalise=True, all_phases=True)
    keys = list(cfg.observation.modalities.obs.low_dim)
    assert keys == ["x_prev", "x_dot_prev", "f_h_prev"]
    obs_utils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": keys, "rgb": []}})
    tr = cfg.train
    ds = rm_dataset.SequenceDataset(hdf5_path=str(out), obs_keys=keys, dataset_keys=list(tr.dataset_keys),
                                    seq_length=tr.seq_length, pad_seq_length=tr.pad_seq_length,
                                    frame_stack=tr.frame_stack, hdf5_cache_mode=tr.hdf5_cache_mode,
                                    hdf5_normalize_obs=tr.hdf5_normalize_obs, filter_by_attribute=tr.hdf5_filter_key,
                                    load_next_obs=tr.hdf5_load_next_obs)
    n = tr.seq_length
    assert len(ds) > 0 and n == cfg.algo.rnn.horizon == 25
    item = ds[0]  # the first 25 steps of the first training demo (no end padding)
    assert item["actions"].shape == (n, 6) and np.abs(item["actions"]).max() <= 1.0
    assert {k: item["obs"][k].shape for k in keys} == {"x_prev": (n, 7), "x_dot_prev": (n, 6), "f_h_prev": (n, 6)}
    np.testing.assert_array_equal(item["obs"]["f_h_prev"][1:], item["actions"][:-1])  # observed: the previous action
    np.testing.assert_array_equal(item["obs"]["f_h_prev"][0], 0.0)  # the demo starts at rest
    valid = rm_dataset.SequenceDataset(hdf5_path=str(out), obs_keys=keys, dataset_keys=["actions"], seq_length=n,
                                       filter_by_attribute=tr.hdf5_validation_filter_key, load_next_obs=False)
    assert len(valid) > 0


def test_export_script_writes_the_export_and_its_summary(tmp_path):
    write_demos(tmp_path / "src.hdf5", [_demo(40, 0), _demo(35, 1)], ENV)
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "export_robomimic.py"), str(tmp_path / "src.hdf5"),
                          "stride=5", "all_phases=true", f"hydra.run.dir={tmp_path / 'run'}"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary == json.loads((tmp_path / "run" / "results.json").read_text())
    out = tmp_path / "src_robomimic_s5.hdf5"
    assert summary["dataset"] == str(out) and summary["demos"] == 10 and summary["frames"] == 75
    with h5py.File(out, "r") as f:
        assert np.abs(f["data/demo_0/actions"][()]).max() <= 1.0  # normalised by default
