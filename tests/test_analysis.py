"""Dataset analysis: binned statistics against brute force, summary figures, the analysis script."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from warp_assembly.demos import analysis
from warp_assembly.demos.dataset import Demo, load_demos, make_env_args, write_demos
from warp_assembly.demos.modes import force_modes

ROOT = Path(__file__).resolve().parents[1]
ENV = make_env_args("toy_brick", {"dt": 0.01})
FIGURES = ["xyz_traces.png", "f_h_band.png", "f_h_variance.png", "histograms.png", "features_over_time.png",
           "durations.png", "durations_by_order.png", "force_modes.png"]  # fmt: skip


def synthetic_demo(i: int, rng, start=None) -> Demo:
    """An approach from ~30 mm along x with wiggling t_z, longer for later 'inexperienced' indices."""
    T = int(rng.integers(150, 400))
    s = np.linspace(1.0, 0.0, T) ** 1.5
    x = np.zeros((T, 7))
    start = np.array([0.03, 0.002, 0.01]) + 0.002 * rng.standard_normal(3) if start is None else start
    x[:, :3] = s[:, None] * start
    yaw = 0.05 * np.sin(np.linspace(0, 6 * np.pi, T)) * s
    x[:, 3], x[:, 6] = np.cos(yaw / 2), np.sin(yaw / 2)
    f_h = np.zeros((T, 6))
    f_h[:, 0] = -20 + 5 * rng.standard_normal(T)
    f_h[:, 5] = 2.0 * np.sign(np.sin(np.linspace(0, rng.uniform(10, 30), T)))
    x_dot = np.gradient(x[:, :6], 0.01, axis=0)
    pose = x[0].copy()
    return Demo(x=x, x_dot=x_dot, f_h=f_h, t=np.arange(T) * 0.01,
                meta={"task": "toy_brick", "start_pose": pose, "seed": i, "success": True})  # fmt: skip


@pytest.fixture(scope="module")
def dataset_path(tmp_path_factory):
    rng = np.random.default_rng(0)
    demos = [synthetic_demo(i, rng) for i in range(14)]
    shared = demos[0].x[0, :3]
    demos += [synthetic_demo(100 + i, rng, start=shared) for i in range(3)]  # three more from demo 0's start
    path = tmp_path_factory.mktemp("analysis") / "demos.hdf5"
    write_demos(path, demos, ENV)
    return path


def test_binned_stats_match_brute_force():
    rng = np.random.default_rng(1)
    d = rng.uniform(-0.005, 0.05, 3000)
    d[:3] = [0.0, 0.04, 0.04]  # both outer edges count
    v = rng.standard_normal((3000, 6)) * [1, 2, 3, 4, 5, 6] + 100.0
    edges = np.linspace(0.0, 0.04, 41)
    edges = np.insert(edges, 2, edges[1] + 1e-12)  # a bin too thin to hold a frame
    st = analysis.binned_stats(d, v, edges)
    for k in range(len(edges) - 1):
        last = k == len(edges) - 2
        sel = (d >= edges[k]) & ((d <= edges[k + 1]) if last else (d < edges[k + 1]))
        assert st.count[k] == sel.sum()
        if sel.sum() == 0:
            assert np.isnan(st.mean[k]).all() and np.isnan(st.var[k]).all()
            continue
        np.testing.assert_allclose(st.min[k], v[sel].min(0))
        np.testing.assert_allclose(st.max[k], v[sel].max(0))
        np.testing.assert_allclose(st.mean[k], v[sel].mean(0))
        np.testing.assert_allclose(st.var[k], v[sel].var(0), rtol=1e-9)
    assert st.count.sum() == ((d >= 0) & (d <= 0.04)).sum()
    assert st.count[1] == 0


def test_bin_index_and_bad_edges():
    edges = np.array([0.0, 1.0, 2.0])
    np.testing.assert_array_equal(analysis.bin_index(np.array([-0.1, 0.0, 0.99, 1.0, 2.0, 2.1]), edges), [-1, 0, 0, 1, 1, -1])
    with pytest.raises(ValueError, match="increasing"):
        analysis.bin_index(np.zeros(2), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match=r"\(T, 7\)"):
        analysis.distance_to_goal(np.zeros((4, 6)))


def test_histogram_columns_sum_to_bin_counts():
    rng = np.random.default_rng(2)
    d = rng.uniform(0, 0.05, 2000)
    v = rng.standard_normal((2000, 6))
    v[:, 2] = 7.0  # a constant feature still gets a valid value range
    edges = np.linspace(0, 0.04, 181)
    counts, vedges = analysis.histogram2d(d, v, edges, 60)
    assert counts.shape == (6, 180, 60) and vedges.shape == (6, 61)
    per_bin = analysis.binned_stats(d, v, edges).count
    for j in range(6):
        np.testing.assert_array_equal(counts[j].sum(axis=1), per_bin)
    assert vedges[0, 0] == pytest.approx(v[d <= 0.04, 0].min())
    assert counts[2].sum(axis=0).max() == per_bin.sum()  # constant feature: one value bin


def test_trend_and_running_mean():
    order = np.arange(40)
    dur = 30.0 - 0.25 * order
    tr = analysis.duration_trend(dur, order)
    assert tr["slope_s_per_demo"] == pytest.approx(-0.25)
    assert tr["first_quarter_mean_s"] > tr["last_quarter_mean_s"]
    assert tr["spearman_rho"] == pytest.approx(-1.0) and tr["spearman_rho_ci"][1] == pytest.approx(-1.0)
    rng = np.random.default_rng(0)  # a weak trend under noise: ρ < 0, interval below 0; no trend: it straddles 0
    order = np.arange(400)
    weak = analysis.duration_trend(30.0 - 0.01 * order + rng.normal(0, 2, 400), order)
    flat = analysis.duration_trend(30.0 + rng.normal(0, 2, 400), order)
    assert weak["spearman_rho_ci"][0] < weak["spearman_rho"] < weak["spearman_rho_ci"][1] < 0
    assert flat["spearman_rho_ci"][0] < 0 < flat["spearman_rho_ci"][1]
    v = np.arange(10.0)
    np.testing.assert_allclose(analysis.running_mean(v, 3), [np.mean(v[max(0, i - 2): i + 1]) for i in range(10)])


def test_summary_and_start_groups(dataset_path):
    ds = load_demos(dataset_path)
    s = analysis.summary(ds)
    dur = ds.durations()
    assert s["demos"] == 17 == s["successful"]
    assert s["frames"] == sum(d.num_samples for d in ds.demos)
    np.testing.assert_allclose(s["duration_quartiles_s"], np.quantile(dur, [0.25, 0.5, 0.75]))
    assert s["duration_s"]["median"] == pytest.approx(np.median(dur))
    assert s["frame_rate_hz"] == pytest.approx(100.0)
    assert s["masks"]["train"] + s["masks"]["valid"] == 17
    groups = analysis.group_by_start_pose(ds)
    assert sorted(groups[0]) == [0, 14, 15, 16] and all(len(g) == 1 for g in groups[1:])
    assert analysis.nearest_start_poses(ds, 5)[:4] == [0, 14, 15, 16]


@pytest.mark.long
def test_script_writes_every_figure_and_the_summary(dataset_path, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts/analyze_dataset.py"), str(dataset_path), f"hydra.run.dir={out}", "same_start=4",
         "modes_queries=20", "modes_neighbours=8"],
        capture_output=True, text=True, timeout=240, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in FIGURES:
        assert (out / name).stat().st_size > 5000, name
    res = json.loads((out / "results.json").read_text())
    assert res["demos"] == 17 and res["figures"] == sorted(FIGURES)
    assert res["same_start_exact"] is True and res["same_start_demos"] == ["demo_0", "demo_14", "demo_15", "demo_16"]
    assert res["dataset_size_mb"] == pytest.approx(dataset_path.stat().st_size / 2**20)
    assert 0 < res["frames_within_max_distance"] <= res["frames"]
    # the fixture's t_z is a +-2 N m square wave in every demo (two modes wherever demos of either sign meet),
    # f_x unimodal noise about -20 N, the other axes zero: the modes are t_z's and only t_z's
    modes = res["force_modes"]
    assert modes["queries"] == 20 and modes["bimodal_fraction"] > 0.5
    assert modes["by_axis"]["t_z"] == modes["bimodal_fraction"]
    assert all(v == 0.0 for k, v in modes["by_axis"].items() if k != "t_z")
    assert modes["null_fraction"] < 0.15  # Gaussian look-alikes of the same neighbourhoods: rarely bimodal
    # the same figures as the library call on the same file
    ref = force_modes(load_demos(dataset_path), 20, 8).to_dict()
    assert modes["bimodal_fraction"] == pytest.approx(ref["bimodal_fraction"]) and modes["by_axis"] == ref["by_axis"]


def test_creation_order_uses_trial_index_over_write_order(tmp_path):
    rng = np.random.default_rng(5)
    demos = [synthetic_demo(i, rng) for i in range(4)]
    for d, trial in zip(demos, [3, 0, 2, 1]):  # written as they finished, not as they started
        d.meta["trial"] = trial
    write_demos(tmp_path / "d.hdf5", demos, ENV)
    ds = load_demos(tmp_path / "d.hdf5")
    assert analysis.creation_order(ds).tolist() == [3, 0, 2, 1]
    del demos[0].meta["trial"]
    write_demos(tmp_path / "e.hdf5", demos, ENV, append=False)
    assert analysis.creation_order(load_demos(tmp_path / "e.hdf5")).tolist() == [0, 1, 2, 3]
