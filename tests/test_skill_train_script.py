"""scripts/train_skill.py end to end on a tiny HDF5 dataset, including resume into the same run folder."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skill_model.synthetic import synthetic_demos
from warp_assembly.demos import dataset

ROOT = Path(__file__).resolve().parents[1]


def _write_tiny_dataset(path):
    demos = [
        dataset.Demo(x=d.x, x_dot=d.x_dot, f_h=d.f_h, t=d.t,
                     meta={"task": "toy", "start_pose": d.x[0], "seed": i, "success": True})
        for i, d in enumerate(synthetic_demos(8, seed=0, min_steps=60, max_steps=90))
    ]
    dataset.write_demos(path, demos, dataset.make_env_args("toy", {}), valid_fraction=0.25, seed=0)


def _run(run_dir, data, *overrides):
    cmd = [sys.executable, str(ROOT / "scripts" / "train_skill.py"), f"dataset={data}", f"hydra.run.dir={run_dir}",
           "progress=false", "threads=1", "train.batch_size=16", "train.eval_interval=10",
           "train.checkpoint_interval=10", "train.eval_samples=32", "skill.param_budget=3000", *overrides]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.long
def test_train_skill_script_smoke_and_resume(tmp_path):
    data = tmp_path / "tiny.hdf5"
    _write_tiny_dataset(data)
    first = _run(tmp_path / "run", data, "train.memory=4", "train.iterations=20")
    assert first["iterations"] == 20 and first["valid_demos"] >= 1 and first["train_demos"] >= 1
    assert abs(first["parameters"] - 3000) / 3000 < 0.1
    for key in ("checkpoint", "curve_csv", "curve_png"):
        assert Path(first[key]).is_file()
    assert json.loads((tmp_path / "run" / "results.json").read_text()) == first
    # re-launching into the same folder with a larger budget continues from iteration 20
    second = _run(tmp_path / "run", data, "train.memory=4", "train.iterations=30")
    fresh = _run(tmp_path / "fresh", data, "train.memory=4", "train.iterations=30")
    assert second["iterations"] == 30
    np.testing.assert_array_equal(second["final_eval_loss"], fresh["final_eval_loss"])


@pytest.mark.long
def test_train_skill_script_memoryless_baseline(tmp_path):
    data = tmp_path / "tiny.hdf5"
    _write_tiny_dataset(data)
    out = _run(tmp_path / "run", data, "skill=mlp_mdn", "train.iterations=10")  # the config sets N = 0
    assert out["model"]["cell"] == "mlp" and out["memory"] == 0


def test_select_demos_unions_masks_and_never_trains_on_held_out_demos(tmp_path):
    from skill_model.jobs import select_demos

    data = tmp_path / "tiny.hdf5"
    _write_tiny_dataset(data)
    ds = dataset.load_demos(data)
    by_key = dict(zip(ds.keys, ds.demos))
    train, valid = select_demos(ds, "q0_q1+q3_inf", "valid")
    expected = (set(ds.masks["q0_q1"]) | set(ds.masks["q3_inf"])) - set(ds.masks["valid"])
    assert {id(d) for d in train} == {id(by_key[k]) for k in expected}
    assert {id(d) for d in valid} == {id(by_key[k]) for k in ds.masks["valid"]}
    with pytest.raises(ValueError, match="no filter key 'q9'"):
        select_demos(ds, "q0_q1+q9", "valid")


def _state(checkpoint):
    from skill_model.checkpoint import load_checkpoint

    return load_checkpoint(checkpoint)["model_state"]


@pytest.mark.long
def test_a_model_trained_already_is_taken_over_not_trained_again(tmp_path):
    """reuse_trained: a run with the same training inputs copies the finished one (bit for bit what training
    would have given, since a fresh run reproduces it exactly); a changed seed, mask or dataset trains anew."""
    import torch

    data = tmp_path / "tiny.hdf5"
    _write_tiny_dataset(data)
    args = ("train.memory=4", "train.iterations=20")
    first = _run(tmp_path / "sweeps" / "a", data, *args)
    assert len(first["identity"]) == 64 and first["reused_from"] is None
    fresh = _run(tmp_path / "fresh", data, *args)  # what training again gives: exactly the same model
    assert fresh["identity"] == first["identity"] and fresh["final_eval_loss"] == first["final_eval_loss"]
    a, b = _state(tmp_path / "sweeps" / "a" / "checkpoint.pt"), _state(tmp_path / "fresh" / "checkpoint.pt")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)

    taken = _run(tmp_path / "sweeps" / "b", data, *args, f"reuse_trained={tmp_path / 'sweeps'}")
    assert taken["reused_from"] == "a"  # relative to reuse_trained: the same on every machine
    assert (tmp_path / "sweeps" / "b" / "checkpoint.pt").read_bytes() == (tmp_path / "sweeps" / "a" / "checkpoint.pt").read_bytes()
    same = {k for k in first if k not in ("checkpoint", "curve_csv", "curve_png", "reused_from")}
    assert {k: taken[k] for k in same} == {k: first[k] for k in same}
    assert (tmp_path / "sweeps" / "b" / "curve.csv").read_text() == (tmp_path / "sweeps" / "a" / "curve.csv").read_text()
    # a run resumed for longer since, still training: its checkpoint is past its record, nothing is taken over
    from skill_model.reuse import adopt

    record = json.loads((tmp_path / "sweeps" / "a" / "results.json").read_text())
    with pytest.raises(RuntimeError, match="not at iteration 19"):
        adopt(tmp_path / "sweeps" / "a", tmp_path / "late", record["iterations"] - 1)
    assert not (tmp_path / "late" / "checkpoint.pt").exists()
    # anything that changes the model: trained anew, with another identity
    for name, extra in (("seed", "seed=1"), ("mask", "train_mask=q0_q1+q1_q2+q2_q3"), ("noise", "train.wrench_input_noise=1.0")):
        other = _run(tmp_path / "sweeps" / name, data, *args, extra, f"reuse_trained={tmp_path / 'sweeps'}")
        assert other["reused_from"] is None and other["identity"] != first["identity"], name


def test_the_training_identity_sees_every_byte_of_the_data():
    from skill_model.model import ModelConfig
    from skill_model.reuse import training_identity
    from skill_model.training import TrainConfig

    demos = synthetic_demos(4, seed=0, min_steps=30, max_steps=40)
    base = training_identity(ModelConfig(), TrainConfig(), demos[:3], demos[3:], 1)
    assert base == training_identity(ModelConfig(), TrainConfig(), demos[:3], demos[3:], 1)
    nudged = [dataset.Demo(x=d.x, x_dot=d.x_dot, f_h=d.f_h.copy(), t=d.t) for d in demos]
    nudged[1].f_h[7, 2] = np.nextafter(nudged[1].f_h[7, 2], np.inf)
    assert training_identity(ModelConfig(), TrainConfig(), nudged[:3], nudged[3:], 1) != base
    assert training_identity(ModelConfig(), TrainConfig(), demos[:2], demos[2:], 1) != base  # another split
    assert training_identity(ModelConfig(), TrainConfig(), demos[:3], demos[3:], 2) != base  # another thread count
    assert training_identity(ModelConfig(k=8), TrainConfig(), demos[:3], demos[3:], 1) != base
    assert training_identity(ModelConfig(), TrainConfig(iterations=10), demos[:3], demos[3:], 1) != base


def test_the_k_units_sweep_holds_the_lstm_at_k4s_units_and_its_k4_is_the_k_sweeps_model(tmp_path):
    """``skill.units_of_k``: every k of configs/sweep/k_units.yaml gets the units the budget gives k = 4, so its
    k = 4 model is the k sweep's (the same training identity: copied, not trained again)."""
    from hydra import compose, initialize_config_dir

    from skill_model.jobs import training_inputs
    from skill_model.reuse import training_identity

    data = tmp_path / "tiny.hdf5"
    _write_tiny_dataset(data)
    got = {}
    with initialize_config_dir(str(ROOT / "configs"), version_base=None):
        for sweep in ("k", "k_units"):
            for k in (4, 16, 32):
                model, train, _, demos, valid = training_inputs(compose(f"sweep/{sweep}", [f"dataset={data}", f"skill.k={k}"]))
                got[sweep, k] = model.units, training_identity(model, train, demos, valid, 1)
    assert [got["k_units", k][0] for k in (4, 16, 32)] == [got["k", 4][0]] * 3 == [45] * 3  # 15·10³ at k = 4
    assert got["k", 16][0] < got["k", 4][0] and got["k", 32][0] < got["k", 16][0]  # the budget shrinks the LSTM
    assert got["k_units", 4][1] == got["k", 4][1] and got["k_units", 16][1] != got["k", 16][1]
