"""scripts/train_skill.py end to end on a tiny HDF5 dataset, including resume into the same run folder."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

dataset = pytest.importorskip("warp_assembly.demos.dataset", reason="warp_assembly.demos.dataset is not on main yet")

from skill_model.synthetic import synthetic_demos  # noqa: E402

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
