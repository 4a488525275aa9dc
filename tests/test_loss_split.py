"""The held-out loss split into pushing and let-go steps (skill_model/loss_split.py)."""

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from skill_model.checkpoint import (export_inference_checkpoint, load_skill_model, model_payload, save_checkpoint,
                                    trained_model_file)
from skill_model.loss_split import let_go_labels, score_sweep
from skill_model.model import ModelConfig
from skill_model.shared_samples import demo_means, pivot_losses, shared_pivots
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model
from warp_assembly.demos.dataset import Demo, load_demos, make_env_args, write_demos
from warp_assembly.tasks.library import make_task


def _with_let_go(demos, every: int = 7, length: int = 3):
    """The demos with the wrench set exactly to zero for ``length`` steps out of every ``every``."""
    out = []
    for d in demos:
        f_h = d.f_h.copy()
        f_h[(np.arange(len(f_h)) % every) < length] = 0.0
        out.append(Demo(x=d.x, x_dot=d.x_dot, f_h=f_h, t=d.t, meta={"task": "toy_brick", "start_pose": d.x[0],
                                                                   "seed": 0, "success": True}))
    return out


def test_let_go_labels_are_the_labels_with_every_wrench_component_exactly_zero():
    demos = synthetic_demos(2, 0, 20, 20)
    demos[0].f_h[5] = 0.0  # let go: the label of pivot 3 at stride 2
    demos[0].f_h[6, :5] = 0.0  # one component still pushes
    demos[1].f_h[0] = 0.0  # the pivot's own row, not a label at stride 2 of any pivot below
    got = let_go_labels(demos, np.array([3, 4, 20, 21]), stride=2)
    np.testing.assert_array_equal(got, [True, False, False, False])
    assert let_go_labels(demos, np.array([18]), stride=2)[0]  # row 20 = demo 1's first row


def _sweep(tmp: Path, valid_masks=("valid", "valid")) -> Path:
    """A sweep folder of two untrained models (memory 1 and 3, named k_16 and k_2) over a dataset with let-go steps."""
    dataset = tmp / "demos.hdf5"
    write_demos(dataset, _with_let_go(synthetic_demos(8, 0, 60, 90)),
                make_env_args("toy_brick", make_task("toy_brick").sim_params.to_dict()), valid_fraction=0.5, seed=0)
    train = load_demos(dataset).demos
    sweep = tmp / "sweep"
    for name, (k, memory), mask in zip(("k_16", "k_2"), ((16, 1), (2, 3)), valid_masks):
        folder = sweep / "seed_0" / name
        (folder / ".hydra").mkdir(parents=True)
        OmegaConf.save({"dataset": str(dataset), "train_mask": "train", "valid_mask": mask}, folder / ".hydra" / "config.yaml")
        model = build_model(ModelConfig(units=8, k=k, stride=2), train, seed=k)
        save_checkpoint(folder / "checkpoint.pt", {**model_payload(model), "train_config": {"memory": memory}})
    return sweep


def test_score_sweep_splits_each_models_loss_on_the_steps_the_longest_memory_allows(tmp_path):
    sweep = _sweep(tmp_path)
    rows, summary = score_sweep(sweep, step=1)
    data = load_demos(tmp_path / "demos.hdf5")
    valid = [d for k, d in zip(data.keys, data.demos) if k in set(data.masks["valid"])]
    pivots, demo = shared_pivots(np.array([len(d.x) for d in valid]), 3, 2, 1)  # memory 3 is the longest
    let_go = let_go_labels(valid, pivots, 2)
    assert summary["pivots"] == pivots.size and summary["memory"] == 3
    assert summary["let_go_share"] == pytest.approx(let_go.mean()) and 0.3 < let_go.mean() < 0.5  # 3 of every 7
    assert list(summary["models"]) == ["k_2", "k_16"]  # by value, not by name
    for name, memory in (("k_16", 1), ("k_2", 3)):
        model = load_skill_model(sweep / "seed_0" / name / "checkpoint.pt")
        loss = pivot_losses(model, memory, valid, pivots)
        for kind, mask in (("loss", np.ones_like(let_go)), ("push_loss", ~let_go), ("let_go_loss", let_go)):
            per_demo = demo_means(loss[mask], demo[mask], len(valid))
            assert summary["models"][name][kind] == pytest.approx(np.nanmean(per_demo), rel=1e-9)
    assert {r[1] for r in rows} == {"k_2", "k_16"} and all(r[3] == "mdn" for r in rows)


def test_score_sweep_refuses_models_held_out_on_other_demos(tmp_path):
    with pytest.raises(ValueError, match="different held-out demos"):
        score_sweep(_sweep(tmp_path, valid_masks=("valid", "train")), step=1)


def test_score_sweep_reads_the_models_a_results_archive_ships(tmp_path):
    """A sweep restored from the results archive holds each model's inference form (skill.pt) instead of its
    training checkpoint, and scores the same."""
    sweep = _sweep(tmp_path)
    rows, _ = score_sweep(sweep, step=1)
    folder = sweep / "seed_0" / "k_2"
    export_inference_checkpoint(folder / "checkpoint.pt", folder / "skill.pt")
    assert trained_model_file(folder) == folder / "checkpoint.pt"  # the training checkpoint first
    (folder / "checkpoint.pt").unlink()
    assert trained_model_file(folder) == folder / "skill.pt"
    assert score_sweep(sweep, step=1)[0] == rows
    (folder / "skill.pt").unlink()
    assert trained_model_file(folder) is None
    assert [r[1] for r in score_sweep(sweep, step=1)[0]] == ["k_16"]
