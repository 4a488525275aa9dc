"""Training loop of section 3.3.4: Adam on mini-batches of random subsequences, held-out learning curves,
atomic checkpoints and exact resumption."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from skill_model.checkpoint import CheckpointError, load_checkpoint, model_from_payload, model_payload, save_checkpoint
from skill_model.curves import plot_curves, write_curve_csv
from skill_model.features import FEATURE_WIDTHS, WRENCH_DIM, DemoLike, feature_columns, n_inputs, stack_demos
from skill_model.mdn import mixture_mean, mixture_nll
from skill_model.model import ModelConfig, SkillModel
from skill_model.sampler import SubsequenceSampler
from skill_model.standardise import Standardiser

# what a training checkpoint adds to the model fields, needed to continue the run exactly
RESUME_KEYS = ("train_config", "optimiser", "sampler_rng", "dropout_rng", "curve", "iteration", "wall_s")


@dataclass(frozen=True)
class TrainConfig:
    """Hyperparameters of a training run (defaults: section 3.3.4 and Fig. 5.4–5.7).

    ``memory`` is N (inputs per sample ``N + 1``); evaluation every ``eval_interval`` iterations on a
    fixed set of ``eval_samples`` held-out subsequences; checkpoints every ``checkpoint_interval``
    iterations (a multiple of ``eval_interval``). With ``patience`` set, training stops once the held-out
    loss has not improved by ``min_delta`` for that many evaluations.

    ``wrench_input_noise`` (standardised units, 0 = off) adds Gaussian noise to the fed-back wrench inputs
    ``f_h`` of every training subsequence, the labels staying clean: a model that sees ``f_h`` learns mostly
    persistence (``f_h[t+s] ≈ f_h[t]``), which in closed loop settles at a weak wrench
    (docs/imitation_fidelity.md); the noise makes that shortcut unreliable so the state must carry the prediction.
    """

    memory: int = 25
    iterations: int = 20_000
    batch_size: int = 128
    lr: float = 5e-4
    grad_clip: float = 1.0
    eval_interval: int = 250
    checkpoint_interval: int = 1000
    eval_samples: int = 4096
    seed: int = 0
    patience: int | None = None
    min_delta: float = 1e-3
    wrench_input_noise: float = 0.0
    device: str = "cpu"

    def __post_init__(self) -> None:
        for name in ("iterations", "batch_size", "eval_interval", "checkpoint_interval", "eval_samples"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.checkpoint_interval % self.eval_interval:
            raise ValueError(
                f"checkpoint_interval ({self.checkpoint_interval}) must be a multiple of eval_interval ({self.eval_interval})"
            )
        if not (math.isfinite(self.wrench_input_noise) and self.wrench_input_noise >= 0.0):
            raise ValueError(f"wrench_input_noise must be finite and >= 0 (standardised units); got {self.wrench_input_noise}")
        if self.memory < 0 or self.lr <= 0 or self.grad_clip <= 0:
            raise ValueError(f"need memory >= 0, lr > 0, grad_clip > 0; got {self.memory}, {self.lr}, {self.grad_clip}")


@dataclass
class TrainResult:
    """Outcome of :func:`train`: the model (eval mode), its learning curve and where things were written."""

    model: SkillModel
    curve: list[dict[str, float]]
    checkpoint: Path
    curve_csv: Path
    curve_png: Path
    stopped_early: bool


def fit_standardisers(demos: Sequence[DemoLike]) -> tuple[Standardiser, Standardiser]:
    """Input (19 features) and label (``f_h``, 6) standardisers over all steps of ``demos``."""
    rows, _ = stack_demos(demos)
    inputs = Standardiser.fit(rows)
    return inputs, inputs.select(np.arange(19 - WRENCH_DIM, 19))


def build_model(config: ModelConfig, train_demos: Sequence[DemoLike], seed: int) -> SkillModel:
    """A freshly initialised model whose standardisers are fitted on ``train_demos``.

    Weights are drawn from a torch RNG seeded with ``seed`` inside ``fork_rng``, leaving the global one alone.
    """
    inputs, labels = fit_standardisers(train_demos)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return SkillModel(config, inputs, labels)


def _samplers(model: SkillModel, train_demos, valid_demos, memory: int, seeds) -> tuple[SubsequenceSampler, SubsequenceSampler]:
    cols = feature_columns(model.config.features)
    inputs, labels = model.standardisers()

    def to_inputs(rows):
        return inputs.apply(rows)[:, cols]

    stride, pad, pairing = model.config.stride, model.config.start_padding, model.config.wrench_pairing
    train = SubsequenceSampler.from_demos(train_demos, to_inputs, labels.apply, memory, seeds[0], stride, pad, pairing)
    valid = SubsequenceSampler.from_demos(valid_demos, to_inputs, labels.apply, memory, seeds[1], stride, pad, pairing)
    return train, valid


@torch.no_grad()
def held_out_loss(model: SkillModel, inputs: torch.Tensor, labels: torch.Tensor, chunk: int = 2048) -> tuple[float, float]:
    """``(loss, mse)`` over standardised ``inputs (n, N+1, F)`` and ``labels (n, 6)``.

    ``loss`` is the NLL (eq. 3.19) for MDN models and the MSE for the deterministic one; ``mse`` is the
    squared error of the least-squares estimate, summed over the 6 wrench dims, for every model.
    """
    was_training = model.training
    model.eval()
    nll_sum = mse_sum = 0.0
    for i in range(0, inputs.shape[0], chunk):
        params, _ = model(inputs[i : i + chunk])
        y = labels[i : i + chunk]
        mse_sum += (mixture_mean(params) - y).square().sum().item()
        if model.config.head == "mdn":
            nll_sum += mixture_nll(params, y).item() * y.shape[0]
    model.train(was_training)
    n = inputs.shape[0]
    mse = mse_sum / n
    return (nll_sum / n if model.config.head == "mdn" else mse), mse


def train(
    model_config: ModelConfig,
    train_demos: Sequence[DemoLike],
    valid_demos: Sequence[DemoLike],
    config: TrainConfig,
    out_dir: str | os.PathLike,
    resume: bool = True,
    callback: Callable[[dict[str, float]], None] | None = None,
    progress: bool = True,
) -> TrainResult:
    """Train a skill model; write ``checkpoint.pt``, ``curve.csv`` and ``curve.png`` into ``out_dir``.

    If ``resume`` and ``out_dir/checkpoint.pt`` exists, training continues from it and — because model,
    Adam, sampler and dropout RNG states are all restored — produces exactly the curve an uninterrupted
    run with the same seed would have. ``callback`` receives each new curve row after it is logged.
    """
    if model_config.cell == "mlp" and config.memory != 0:
        raise ValueError(f"the memoryless 'mlp' model sees one step only: set memory N = 0 (got {config.memory})")
    out_dir = Path(out_dir)
    ckpt_path, csv_path, png_path = out_dir / "checkpoint.pt", out_dir / "curve.csv", out_dir / "curve.png"
    device = torch.device(config.device)
    init_seed, sampler_seed, eval_seed, dropout_seed = np.random.SeedSequence(config.seed).generate_state(4)

    payload = load_checkpoint(ckpt_path) if resume and ckpt_path.exists() else None
    if payload is not None:
        missing = [k for k in RESUME_KEYS if k not in payload]
        if missing:
            raise CheckpointError(f"{ckpt_path} cannot be resumed: it lacks {missing} (an inference-only "
                                  "checkpoint?); use a fresh out_dir or resume=False")
        if payload["model_config"] != model_config.to_dict() or payload["train_config"] != _resumable(config):
            raise ValueError(
                f"{ckpt_path} was written by a different configuration; use a fresh out_dir or resume=False.\n"
                f"checkpoint: {payload['model_config']} {payload['train_config']}\n"
                f"requested:  {model_config.to_dict()} {_resumable(config)}"
            )
        model = model_from_payload(payload, device)
    else:
        model = build_model(model_config, train_demos, int(init_seed)).to(device)
    model.train()
    train_sampler, valid_sampler = _samplers(model, train_demos, valid_demos, config.memory, (sampler_seed, eval_seed))
    noisy = _wrench_input_slice(model.config.features) if config.wrench_input_noise > 0.0 else None
    eval_in, eval_lab = (torch.from_numpy(a).to(device) for a in valid_sampler.sample(config.eval_samples))
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr)
    dropout_gen = torch.Generator(device=device)
    dropout_gen.manual_seed(int(dropout_seed))
    curve: list[dict[str, float]] = []
    start, wall_offset = 0, 0.0
    if payload is not None:
        optimiser.load_state_dict(payload["optimiser"])
        train_sampler.rng_state = payload["sampler_rng"]
        dropout_gen.set_state(payload["dropout_rng"])
        curve, start, wall_offset = payload["curve"], payload["iteration"], payload["wall_s"]
    else:
        # the untrained model's held-out loss anchors the curve (and the plateau criterion)
        loss0, mse0 = held_out_loss(model, eval_in, eval_lab)
        curve.append({"iteration": 0, "train_loss": math.nan, "eval_loss": loss0, "eval_mse": mse0, "wall_s": 0.0})

    def checkpoint(iteration: int, wall: float) -> None:
        payload = model_payload(model)
        payload.update(
            train_config=_resumable(config),
            optimiser=optimiser.state_dict(),
            sampler_rng=train_sampler.rng_state,
            dropout_rng=dropout_gen.get_state(),
            curve=curve,
            iteration=iteration,
            wall_s=wall,
        )
        save_checkpoint(ckpt_path, payload)
        write_curve_csv(curve, csv_path)

    t0 = time.perf_counter() - wall_offset
    running, stopped_early = 0.0, _plateaued(curve, config)
    first = config.iterations if stopped_early else start
    bar = tqdm(range(first, config.iterations), initial=start, total=config.iterations, disable=not progress, desc="train")
    for it in bar:
        inputs, labels = (torch.from_numpy(a).to(device) for a in train_sampler.sample(config.batch_size))
        if noisy is not None:
            # drawn from the dropout generator, whose state the checkpoint keeps: resumes stay exact
            noise = torch.randn(inputs[..., noisy].shape, generator=dropout_gen, device=device, dtype=inputs.dtype)
            inputs[..., noisy] += config.wrench_input_noise * noise
        loss = model.loss(inputs, labels, dropout_gen)
        if not torch.isfinite(loss):
            raise FloatingPointError(f"non-finite training loss {loss.item()} at iteration {it + 1}")
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
        optimiser.step()
        running += loss.item()
        done = it + 1
        if done % config.eval_interval == 0 or done == config.iterations:
            eval_loss, eval_mse = held_out_loss(model, eval_in, eval_lab)
            n = done - int(curve[-1]["iteration"])
            row = {"iteration": done, "train_loss": running / n, "eval_loss": eval_loss, "eval_mse": eval_mse,
                   "wall_s": time.perf_counter() - t0}
            curve.append(row)
            running = 0.0
            bar.set_postfix(eval_loss=f"{eval_loss:.3f}")
            stopped_early = _plateaued(curve, config)
            if done % config.checkpoint_interval == 0 or done == config.iterations or stopped_early:
                checkpoint(done, row["wall_s"])
            if callback is not None:
                callback(row)
            if stopped_early:
                break
    bar.close()
    if not ckpt_path.exists():
        checkpoint(int(curve[-1]["iteration"]), curve[-1]["wall_s"])
    plot_curves({f"{model_config.cell}-{model_config.head} k={model_config.k} N={config.memory}": curve}, png_path,
                ylabel="held-out NLL" if model_config.head == "mdn" else "held-out MSE")
    return TrainResult(model.eval(), curve, ckpt_path, csv_path, png_path, stopped_early)


def _wrench_input_slice(features) -> slice:
    """Where ``f_h`` sits among a model's input columns (it is the last block of eq. 3.8 when selected)."""
    if "f_h" not in features:
        raise ValueError(f"wrench_input_noise needs f_h among the model's features; got {list(features)}")
    width = n_inputs(features)
    return slice(width - FEATURE_WIDTHS["f_h"], width)


def _plateaued(curve: list[dict[str, float]], config: TrainConfig) -> bool:
    """True once the last ``patience`` evaluations improved the best loss by less than ``min_delta``."""
    if config.patience is None or len(curve) <= config.patience:
        return False
    losses = [r["eval_loss"] for r in curve]
    return min(losses[-config.patience :]) > min(losses[: -config.patience]) - config.min_delta


def _resumable(config: TrainConfig) -> dict:
    """The config fields that must match for a resume to reproduce the same curve.

    ``iterations`` may grow between runs; ``device`` may change (at the cost of bitwise equality).
    """
    d = asdict(config)
    d.pop("iterations")
    d.pop("device")
    if d["wrench_input_noise"] == 0.0:
        d.pop("wrench_input_noise")  # checkpoints from before the option resume as they did
    return d

