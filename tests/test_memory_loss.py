"""scripts/memory_loss.py's loading of a memory sweep: training checkpoints, or the models a results archive ships."""

from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from scripts.memory_loss import _load_sweep
from skill_model.checkpoint import export_inference_checkpoint, model_payload, save_checkpoint
from skill_model.model import ModelConfig
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model
from warp_assembly.demos.dataset import Demo, load_demos, make_env_args, write_demos
from warp_assembly.tasks.library import make_task


def _memory_sweep(tmp: Path) -> Path:
    """Seed 0 of a memory sweep (N = 1 and 3) of untrained models over a small dataset, as the sweep lays it out."""
    dataset = tmp / "demos.hdf5"
    demos = [Demo(x=d.x, x_dot=d.x_dot, f_h=d.f_h, t=d.t, meta={"task": "toy_brick", "start_pose": d.x[0], "seed": i,
                                                              "success": True})
             for i, d in enumerate(synthetic_demos(6, 0, 40, 60))]
    write_demos(dataset, demos,
                make_env_args("toy_brick", make_task("toy_brick").sim_params.to_dict()), valid_fraction=0.5, seed=0)
    train = load_demos(dataset).demos
    sweep = tmp / "sweep"
    for memory in (1, 3):
        folder = sweep / "seed_0" / f"memory_{memory}"
        (folder / ".hydra").mkdir(parents=True)
        OmegaConf.save({"dataset": str(dataset), "train_mask": "train", "valid_mask": "valid"},
                       folder / ".hydra" / "config.yaml")
        model = build_model(ModelConfig(units=8, k=2, stride=2), train, seed=memory)
        save_checkpoint(folder / "checkpoint.pt", {**model_payload(model), "train_config": {"memory": memory},
                                                   "optimiser": {"state": {}}})
    return sweep


def test_a_restored_memory_sweep_loads_its_shipped_models(tmp_path):
    sweep = _memory_sweep(tmp_path)
    trained, valid, stride = _load_sweep(sweep, [0], [1, 3])
    assert stride == 2 and len(valid) == 3 and "optimiser" in trained[0, 1]
    for memory in (1, 3):  # what restore() leaves: the inference form only
        folder = sweep / "seed_0" / f"memory_{memory}"
        export_inference_checkpoint(folder / "checkpoint.pt", folder / "skill.pt")
        (folder / "checkpoint.pt").unlink()
    shipped, _, _ = _load_sweep(sweep, [0], [1, 3])
    assert "optimiser" not in shipped[0, 1] and shipped[0, 3]["train_config"]["memory"] == 3
    for key in trained:
        for name, weights in trained[key]["model_state"].items():
            torch.testing.assert_close(shipped[key]["model_state"][name], weights, rtol=0, atol=0)
    (sweep / "seed_0" / "memory_3" / "skill.pt").unlink()
    with pytest.raises(FileNotFoundError, match="1 models of the sweep are not trained.*memory_3/checkpoint.pt"):
        _load_sweep(sweep, [0], [1, 3])
