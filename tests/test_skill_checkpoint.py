"""Checkpoints as untrusted files: weights_only loading, clear errors for corrupt, truncated, foreign and
malicious files, and the inference-only export."""

import pickle

import numpy as np
import pytest
import torch

from skill_model import (CheckpointError, ModelConfig, SkillPolicy, TrainConfig, export_inference_checkpoint,
                         load_checkpoint, load_skill_model, train)
from skill_model.synthetic import synthetic_demos


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny trained model's training checkpoint."""
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("ckpt")
    tr, va = synthetic_demos(4, 0, 60, 80), synthetic_demos(2, 1, 60, 80)
    tc = TrainConfig(memory=3, iterations=20, batch_size=8, eval_interval=10, checkpoint_interval=10, eval_samples=16)
    train(ModelConfig(units=6, k=2), tr, va, tc, out, progress=False)
    return out / "checkpoint.pt"


def _inputs(B, seed):
    g = torch.Generator().manual_seed(seed)
    x = torch.zeros(B, 7)
    x[:, :3] = 0.01 * torch.randn(B, 3, generator=g)
    x[:, 3] = 1.0
    return x, 0.01 * torch.randn(B, 6, generator=g), torch.randn(B, 6, generator=g)


def test_export_inference_checkpoint_is_small_and_identical(trained, tmp_path):
    dst = export_inference_checkpoint(trained, tmp_path / "skill.pt")
    full, small = load_checkpoint(trained), load_checkpoint(dst)
    assert "optimiser" in full and not {"optimiser", "sampler_rng", "dropout_rng", "curve"} & set(small)
    assert small["kind"] == "inference" and small["iteration"] == full["iteration"]
    assert dst.stat().st_size < 0.6 * trained.stat().st_size
    # loadable with weights_only=True by plain torch, too
    torch.load(dst, weights_only=True)
    a, b = load_skill_model(trained), load_skill_model(dst)
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items()):
        assert ka == kb and torch.equal(va, vb)
    outs = []
    for path in (trained, dst):
        policy = SkillPolicy.from_checkpoint(path, num_worlds=5, mode="sample", hold=2, seed=3)
        seq = [policy.act(*_inputs(5, s)) for s in range(6)]
        outs.append(torch.stack(seq))
    assert torch.equal(outs[0], outs[1])
    # an inference checkpoint cannot be resumed, and says so
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(dst.read_bytes())
    with pytest.raises(CheckpointError, match="cannot be resumed.*inference-only"):
        train(ModelConfig(units=6, k=2), synthetic_demos(4, 0, 60, 80), synthetic_demos(2, 1, 60, 80),
              TrainConfig(memory=3, iterations=20, batch_size=8, eval_interval=10, checkpoint_interval=10,
                          eval_samples=16), run, progress=False)


_HOSTILE_CALLS: list[str] = []


def _hostile_target() -> None:
    """What the hostile file asks the unpickler to call on load: it only records the call, so that even a
    loader that regressed to full unpickling would run nothing but this."""
    _HOSTILE_CALLS.append("called")


class _Hostile:
    """An object whose pickle names a function to call on load: the shape of a code-running checkpoint."""

    def __reduce__(self):
        return (_hostile_target, ())


def test_a_file_that_would_call_code_on_load_is_refused_and_calls_nothing(trained, tmp_path):
    payload = torch.load(trained, weights_only=True)
    payload["extra"] = _Hostile()
    bad = tmp_path / "hostile.pt"
    torch.save(payload, bad)
    with pytest.raises(CheckpointError, match="refused: .*Python objects other than tensors.*_hostile_target"):
        load_skill_model(bad)
    assert _HOSTILE_CALLS == []


@pytest.mark.parametrize("cut", [0.0, 0.1, 0.5, 0.9, 0.999])
def test_truncated_checkpoint(trained, tmp_path, cut):
    data = trained.read_bytes()
    bad = tmp_path / "cut.pt"
    bad.write_bytes(data[: int(cut * len(data))])
    with pytest.raises(CheckpointError, match="truncated or corrupt|refused"):
        load_checkpoint(bad)


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_corrupt_and_foreign_files(trained, tmp_path):
    noise = tmp_path / "noise.pt"
    noise.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_checkpoint(noise)
    flipped = bytearray(trained.read_bytes())
    flipped[len(flipped) // 2: len(flipped) // 2 + 64] = b"\xff" * 64
    corrupt = tmp_path / "flipped.pt"
    corrupt.write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError):
        load_skill_model(corrupt)
    # weights flipped in place: torch would load them, the records' checksums do not match
    weights = max(load_checkpoint(trained)["model_state"].values(), key=lambda t: t.numel()).numpy().tobytes()
    at = trained.read_bytes().find(weights)
    assert at > 0
    flipped = bytearray(trained.read_bytes())
    flipped[at + 8: at + 12] = bytes(255 - b for b in flipped[at + 8: at + 12])
    corrupt.write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match="corrupt: the bytes of its record .*data/.* do not match"):
        load_checkpoint(corrupt)
    plain = tmp_path / "plain.pkl"  # a pickle, not a torch zip file
    plain.write_bytes(pickle.dumps({"format_version": 1}))
    with pytest.raises(CheckpointError):
        load_checkpoint(plain)
    other = tmp_path / "other.pt"  # a torch file of something else
    torch.save({"state_dict": {"w": torch.zeros(3)}}, other)
    with pytest.raises(CheckpointError, match="not a skill_model checkpoint of format 1"):
        load_checkpoint(other)
    torch.save([torch.zeros(2)], other)
    with pytest.raises(CheckpointError, match="expected a dict"):
        load_checkpoint(other)
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.pt")


@pytest.mark.parametrize("edit, match", [
    (lambda p: p.pop("model_state"), r"missing \['model_state'\]"),
    (lambda p: p["input_standardiser"].update(mean=[0.0] * 18), r"input_standardiser.mean must be 19 finite"),
    (lambda p: p["label_standardiser"].update(std=[0.0] * 6), r"label_standardiser.std must be > 0"),
    (lambda p: p["label_standardiser"].update(mean=[float("nan")] * 6), r"label_standardiser.mean must be 6 finite"),
    (lambda p: p["model_config"].update(units=7), r"weights do not fit model_config"),
    (lambda p: p["model_config"].update(cell="transformer"), r"not a valid ModelConfig"),
    (lambda p: p["model_config"].update(colour="red"), r"not a valid ModelConfig"),
    (lambda p: next(v for v in p["model_state"].values() if v.is_floating_point()).fill_(float("nan")), r"non-finite weights"),
    (lambda p: p.update(model_state={"w": [1, 2]}), r"model_state must be a dict of tensors"),
])
def test_wrong_fields_are_named(trained, tmp_path, edit, match):
    payload = torch.load(trained, weights_only=True)
    edit(payload)
    bad = tmp_path / "bad.pt"
    torch.save(payload, bad)
    with pytest.raises(CheckpointError, match=match):
        load_skill_model(bad)
