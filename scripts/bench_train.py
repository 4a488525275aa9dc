"""Training throughput and time-to-plateau of the skill model (thesis section 3.3.4).

    python scripts/bench_train.py                   # synthetic demonstrations, 15k-parameter LSTM-MDN, N = 25
    python scripts/bench_train.py --dataset data/toy.hdf5 --threads 2

References measured in the same run: a naive sampler that builds each sample in a Python loop (as a
per-sample data loader would), both alone and inside full training iterations. Figures are medians over
repeats. The last stdout line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import numpy as np
import torch

from skill_model import (
    ModelConfig,
    TrainConfig,
    budget_for_k,
    build_model,
    count_parameters,
    time_to_plateau,
    train,
    units_for_budget,
)
from skill_model.features import feature_columns, stack_demos
from skill_model.sampler import SubsequenceSampler
from skill_model.synthetic import synthetic_demos


class NaiveSampler:
    """Reference: one Python iteration per sample, slicing the demo's own array and stacking."""

    def __init__(self, rows_per_demo, labels_per_demo, memory, seed):
        self.rows, self.labels, self.memory = rows_per_demo, labels_per_demo, memory
        self.usable = [i for i, r in enumerate(rows_per_demo) if len(r) > memory + 1]
        self.rng = np.random.default_rng(seed)

    def sample(self, batch_size):
        xs, ys = [], []
        for _ in range(batch_size):
            d = self.usable[self.rng.integers(len(self.usable))]
            t = int(self.rng.integers(self.memory, len(self.rows[d]) - 1))
            xs.append(self.rows[d][t - self.memory : t + 1])
            ys.append(self.labels[d][t + 1])
        return np.stack(xs).astype(np.float32), np.stack(ys).astype(np.float32)


def _median_rate(fn, count, repeats):
    """Median of ``count / seconds`` over ``repeats`` timed calls of ``fn`` (after one warm-up call)."""
    fn()
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        rates.append(count / (time.perf_counter() - t0))
    return statistics.median(rates)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", default=None, help="HDF5 dataset (default: synthetic demonstrations)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--memory", type=int, default=25)
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--budget", type=int, default=15_000)
    ap.add_argument("--batch-size", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--plateau-iterations", type=int, default=30_000, help="upper bound of the plateau run")
    ap.add_argument("--patience", type=int, default=8, help="evaluations without improvement that end it")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    if args.dataset:
        from warp_assembly.demos.dataset import load_demos

        train_demos, valid_demos = load_demos(args.dataset, "train").demos, load_demos(args.dataset, "valid").demos
    else:
        train_demos, valid_demos = synthetic_demos(200, args.seed), synthetic_demos(20, args.seed + 1)
    units = units_for_budget(budget_for_k(args.k, args.budget, {}), "lstm", "mdn", args.k, 19)
    mcfg = ModelConfig(units=units, k=args.k)
    n_params = count_parameters("lstm", "mdn", 19, units, args.k)

    # -- sampler alone --------------------------------------------------------------------------------
    model = build_model(mcfg, train_demos, seed=args.seed)
    inputs, labels = model.standardisers()
    cols = feature_columns(mcfg.features)
    rows, lengths = stack_demos(train_demos)
    std_rows, std_labels = inputs.apply(rows)[:, cols], labels.apply(rows[:, -6:])
    fast = SubsequenceSampler(std_rows, std_labels, lengths, args.memory, seed=args.seed)
    splits = np.cumsum(lengths)[:-1]
    naive = NaiveSampler(np.split(std_rows, splits), np.split(std_labels, splits), args.memory, args.seed)
    b = args.batch_size
    fast_sps = _median_rate(lambda: fast.sample(b), b, args.repeats * 10)
    naive_sps = _median_rate(lambda: naive.sample(b), b, args.repeats * 10)

    # -- full training iterations with either sampler -------------------------------------------------
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=5e-4)
    gen = torch.Generator().manual_seed(args.seed)

    def iterations(sampler, n=20):
        def run():
            for _ in range(n):
                x, y = sampler.sample(b)
                loss = model.loss(torch.from_numpy(x), torch.from_numpy(y), gen)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
                opt.step()

        return _median_rate(run, n, args.repeats)

    fast_its = iterations(fast)
    naive_its = iterations(naive)

    # -- time to plateau ------------------------------------------------------------------------------
    tcfg = TrainConfig(memory=args.memory, iterations=args.plateau_iterations, batch_size=b, eval_interval=250,
                       checkpoint_interval=5000, patience=args.patience, min_delta=1e-3, seed=args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        result = train(mcfg, train_demos, valid_demos, tcfg, tmp, resume=False, progress=True)
    plateau_s, plateau_it = time_to_plateau(result.curve)
    curve_wall = result.curve[-1]["wall_s"]

    out = {
        "bench": "train_skill",
        "dataset": args.dataset or "synthetic(200 train, 20 valid)",
        "threads": args.threads,
        "parameters": n_params,
        "units": units,
        "k": args.k,
        "memory": args.memory,
        "batch_size": b,
        "sampler_samples_per_s": fast_sps,
        "naive_sampler_samples_per_s": naive_sps,
        "sampler_speedup": fast_sps / naive_sps,
        "iterations_per_s": fast_its,
        "samples_per_s": fast_its * b,
        "naive_iterations_per_s": naive_its,
        "iteration_speedup": fast_its / naive_its,
        "plateau_time_s": plateau_s,
        "plateau_iteration": plateau_it,
        "plateau_run_iterations": int(result.curve[-1]["iteration"]),
        "plateau_run_wall_s": curve_wall,
        "plateau_stopped_early": result.stopped_early,
        "initial_eval_nll": result.curve[0]["eval_loss"],
        "best_eval_nll": min(r["eval_loss"] for r in result.curve),
        "plateau_within_5_min": plateau_s <= 300.0,
    }
    for key, val in out.items():
        print(f"{key:>30}: {val}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
