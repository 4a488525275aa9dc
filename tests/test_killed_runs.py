"""Killed runs lose nothing: ``record_demos.py`` and ``train_skill.py`` subprocesses SIGKILLed at random points.

A killed recorder leaves a dataset that opens, holding exactly a prefix of the demos an uninterrupted run
with the same seed writes (every flushed demo intact, bit for bit); a killed training run relaunched into
its folder ends on the same curve and weights as an uninterrupted one.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from skill_model.checkpoint import load_checkpoint
from skill_model.curves import read_curve_csv
from warp_assembly.demos.dataset import DatasetError, load_demos

ROOT = Path(__file__).resolve().parents[1]
# the scripts import this checkout's packages (not another editable install of the project)
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def _kill_after(cmd, cwd, delay_s, ready=None, timeout=240):
    """Start ``cmd``; SIGKILL it ``delay_s`` after ``ready()`` first holds (or after start). Returns its rc."""
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, env=ENV)
    t_end = time.monotonic() + timeout
    while ready is not None and not ready() and proc.poll() is None and time.monotonic() < t_end:
        time.sleep(0.05)
    time.sleep(delay_s)
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    return proc.wait(timeout=60)


def _record_cmd(data, run):
    return [sys.executable, str(ROOT / "scripts" / "record_demos.py"), "num_demos=4", "num_worlds=4",
            "num_operators=2", "max_duration_s=25", "operator=hasty", "write_every=1", f"dataset={data}",
            f"hydra.run.dir={run}", "seed=3"]


@pytest.mark.long
def test_killed_recorder_keeps_every_flushed_demo(tmp_path):
    full = tmp_path / "full.hdf5"
    subprocess.run(_record_cmd(full, tmp_path / "run_full"), cwd=tmp_path, check=True, capture_output=True,
                   timeout=600, env=ENV)
    ref = load_demos(full)
    assert len(ref) == 4
    rng = np.random.default_rng(12)  # the kill points: random, the same in every run, whichever tests run
    outcomes = []
    # one kill at a random time from the start (often before the first flush), two after a first flush
    for k, (wait_for_file, delay) in enumerate([(False, rng.uniform(2.0, 8.0)), (True, rng.uniform(0.0, 1.0)),
                                                (True, rng.uniform(1.0, 6.0))]):
        data = tmp_path / f"killed_{k}.hdf5"
        rc = _kill_after(_record_cmd(data, tmp_path / f"run_{k}"), tmp_path, delay,
                         ready=(lambda d=data: d.exists()) if wait_for_file else None)
        leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(f".{data.name}.")]
        if not data.exists():
            outcomes.append((rc, 0))
            continue
        try:
            got = load_demos(data)
        except DatasetError as err:  # pragma: no cover - the failure this test exists for
            pytest.fail(f"kill {k} (after {delay:.2f} s) left an unreadable dataset: {err}")
        assert 1 <= len(got) <= len(ref)
        for a, b in zip(got.demos, ref.demos):  # a prefix of the uninterrupted run, bit for bit
            for key in ("x", "x_dot", "f_h", "t"):
                np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
            assert a.meta["seed"] == b.meta["seed"] and a.meta["operator"] == b.meta["operator"]
        outcomes.append((rc, len(got)))
        # a temporary file of an interrupted write may remain (it is never read); the dataset itself is whole
        assert all(name.endswith(".tmp") for name in leftovers)
    assert any(n > 0 for _, n in outcomes), outcomes  # at least one kill landed after a flush
    # a relaunch of the killed session completes the dataset: it equals the uninterrupted run's, bit for bit,
    # masks included (nothing stored twice); a finished session relaunched stores nothing more
    last = next(tmp_path / f"killed_{k}.hdf5" for k in (2, 1, 0) if (tmp_path / f"killed_{k}.hdf5").exists())
    for relaunch in ("run_relaunch", "run_again"):
        subprocess.run(_record_cmd(last, tmp_path / relaunch), cwd=tmp_path, check=True, capture_output=True,
                       timeout=600, env=ENV)
        got = load_demos(last)
        assert len(got) == len(ref) and got.masks == ref.masks
        for a, b in zip(got.demos, ref.demos):
            for key in ("x", "x_dot", "f_h", "t"):
                np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    # another session with the same seed would repeat the starts and people: refused, the dataset untouched
    other_cmd = [a if a != "num_demos=4" else "num_demos=2" for a in _record_cmd(last, tmp_path / "run_other")]
    other = subprocess.run(other_cmd, cwd=tmp_path,
                           capture_output=True, text=True, timeout=600, env=ENV)
    assert other.returncode != 0 and "recorded with seed=3 under other settings" in other.stderr, other.stderr[-2000:]
    assert len(load_demos(last)) == len(ref)


def _tiny_dataset(path):
    from skill_model.synthetic import synthetic_demos
    from warp_assembly.demos.dataset import Demo, make_env_args, write_demos

    demos = [Demo(x=d.x, x_dot=d.x_dot, f_h=d.f_h, t=d.t, meta={"task": "toy", "start_pose": d.x[0], "seed": i,
                                                                  "success": True})
             for i, d in enumerate(synthetic_demos(8, seed=0, min_steps=60, max_steps=90))]
    write_demos(path, demos, make_env_args("toy", {}), valid_fraction=0.25, seed=0)


def _train_cmd(data, run):
    return [sys.executable, str(ROOT / "scripts" / "train_skill.py"), f"dataset={data}", f"hydra.run.dir={run}",
            "progress=false", "threads=1", "train.batch_size=16", "train.eval_interval=10",
            "train.checkpoint_interval=10", "train.eval_samples=32", "skill.param_budget=3000", "train.memory=4",
            "skill.stride=1", "train.iterations=400"]


@pytest.mark.long
def test_killed_training_resumes_to_the_same_curve(tmp_path):
    data = tmp_path / "tiny.hdf5"
    _tiny_dataset(data)
    subprocess.run(_train_cmd(data, tmp_path / "full"), cwd=tmp_path, check=True, capture_output=True, timeout=300,
                   env=ENV)
    ref_curve = read_curve_csv(tmp_path / "full" / "curve.csv")
    ref = load_checkpoint(tmp_path / "full" / "checkpoint.pt")
    run = tmp_path / "killed"
    ckpt = run / "checkpoint.pt"
    kills = 0
    rng = np.random.default_rng(13)  # the kill points: random, the same in every run, whichever tests run
    for delay in (rng.uniform(0.0, 0.6), rng.uniform(0.0, 0.6)):  # two kills into the same run, after a checkpoint
        rc = _kill_after(_train_cmd(data, run), tmp_path, delay, ready=ckpt.exists)
        kills += rc == -signal.SIGKILL
        load_checkpoint(ckpt)  # whatever the kill hit, the checkpoint on disk is whole
    assert kills >= 1
    subprocess.run(_train_cmd(data, run), cwd=tmp_path, check=True, capture_output=True, timeout=300,
                   env=ENV)
    curve = read_curve_csv(run / "curve.csv")
    keys = ("iteration", "train_loss", "eval_loss", "eval_mse")
    np.testing.assert_array_equal([[r[k] for k in keys] for r in curve], [[r[k] for k in keys] for r in ref_curve])
    got = load_checkpoint(ckpt)
    for name, value in ref["model_state"].items():
        assert torch.equal(value, got["model_state"][name]), name
