"""Fig. 5.5's held-out loss with every memory N scored on the same samples (section 5.1.4).

    python scripts/memory_loss.py sweep_dir=outputs/sweep_memory seeds=[0,2,3] memories=[1,5,10,25,50,100]

Each model's training curve is scored on held-out samples its own memory allows, so they differ with N
(skill_model/shared_samples.py); this scores every model of the sweep on the pivots the longest N allows, in
the held-out demonstrations the models were trained against. It also scores each model with its encoder
state carried from each demo's start, as the skill runs in closed loop, against the windows it was trained
on, over time into the demos. Writes into the Hydra run folder: shared_loss.csv (per model: the loss on the
shared pivots, mean over held-out demos, beside its curve's best and final loss), demo_losses.csv (per model
and demo, for intervals over demos), over_time.csv (per model and second into the demos: carried and windowed
loss), shared_loss.png, carried_loss.png and results.json.
"""

import json
import warnings
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv, write_json
from assembly_common.warp_runtime import init_warp
from skill_model.checkpoint import load_checkpoint, model_from_payload, trained_model_file
from skill_model.jobs import held_out_demos
from skill_model.shared_samples import carried_losses, demo_means, pivot_losses, shared_pivots


def _plot(memories: list[int], shared: dict, own: dict, path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for seed, losses in shared.items():
        ax.plot(memories, [losses[n] for n in memories], "o", color="C0", alpha=0.45, ms=4)
    ax.plot(memories, [np.mean([s[n] for s in shared.values()]) for n in memories], "-o", color="C0",
            label="shared pivots (mean over seeds; dots: seeds)")
    ax.plot(memories, [np.mean([s[n] for s in own.values()]) for n in memories], "--s", color="C1",
            label="each model's own curve, best (mean over seeds)")
    ax.set(xscale="log", xlabel="memory N (network steps)", ylabel="held-out loss (NLL)",
           title="Fig. 5.5: held-out loss, the same samples for every N")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def _plot_over_time(memories: list[int], over_time: dict, closed_loop_s: float, path: Path) -> Path:
    """Loss per second into the demos, mean over seeds: carried from the start (solid) and windowed (dashed)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    for i, n in enumerate(memories):
        runs = [v for (s, m), v in over_time.items() if m == n]
        seconds = runs[0]["second"]
        for key, style, label in (("carried", "-", f"N={n}"), ("window", "--", None)):
            with warnings.catch_warnings():  # a second no demo lasts to (or no window fits yet): a gap, not a warning
                warnings.simplefilter("ignore", RuntimeWarning)
                mean = np.nanmean([r[key] for r in runs], axis=0)
            ax.plot(seconds + 0.5, mean, style, color=f"C{i}", label=label)
    ax.axvline(closed_loop_s, color="0.6", lw=0.8)
    ax.set_yscale("symlog", linthresh=1.0)  # a memory carried far past its window can be off by tens of nats
    ax.set(xlabel="time into the held-out demo (s)", ylabel="held-out loss (NLL, symlog)",
           title="state carried from the demo's start (solid, as in closed loop) vs the trained window (dashed)")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8, ncol=2)
    return save_figure(fig, path)


def _by_second(values: np.ndarray, seconds: np.ndarray, horizon_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean of ``values (ΣT,)`` (NaN: not scored) per whole second ``< horizon_s``, and how many were scored."""
    bins = np.arange(int(np.ceil(horizon_s)))
    which = np.floor(seconds).astype(np.int64)
    scored = np.isfinite(values) & (which < len(bins))
    counts = np.bincount(which[scored], minlength=len(bins))
    sums = np.bincount(which[scored], weights=values[scored], minlength=len(bins))
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan), counts


def _load_sweep(sweep: Path, seeds: list[int], memories: list[int]) -> tuple[dict, list, int]:
    """The sweep's checkpoints ``{(seed, N): payload}``, the held-out demos they were trained against and their
    stride; raises for a missing model, a memory other than its folder's, or models that do not compare."""
    dirs = {(s, n): sweep / f"seed_{s}" / f"memory_{n}" for s in seeds for n in memories}
    files = {key: trained_model_file(d) for key, d in dirs.items()}
    missing = [str(dirs[key] / "checkpoint.pt") for key, f in files.items() if f is None]
    if missing:
        raise FileNotFoundError(f"{len(missing)} models of the sweep are not trained, e.g. {missing[:3]}")
    valid = held_out_demos(list(dirs.values()))
    payloads = {key: load_checkpoint(f) for key, f in files.items()}
    for (s, n), p in payloads.items():
        recorded = (p.get("train_config") or {}).get("memory")
        if recorded != n:
            raise ValueError(f"{dirs[s, n]}: its checkpoint was trained with memory N = {recorded}, not {n}")
    strides = {p["model_config"]["stride"] for p in payloads.values()}
    if len(strides) != 1:
        raise ValueError(f"the models run at different strides {sorted(strides)}; pivots cannot be shared")
    return payloads, valid, strides.pop()


@hydra.main(config_path="../configs", config_name="memory_loss", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    torch.set_num_threads(int(cfg.threads))
    out = Path(HydraConfig.get().runtime.output_dir)
    sweep = Path(to_absolute_path(str(cfg.sweep_dir)))
    if not (OmegaConf.is_list(cfg.seeds) and OmegaConf.is_list(cfg.memories) and cfg.seeds and cfg.memories):
        raise ValueError(f"seeds and memories must be non-empty lists, e.g. seeds=[0,2,3] memories=[1,5,10]; got "
                         f"seeds={cfg.seeds}, memories={cfg.memories}")
    seeds, memories = [int(s) for s in cfg.seeds], sorted(int(n) for n in cfg.memories)
    closed_loop_s = float(cfg.closed_loop_s)
    payloads, valid, stride = _load_sweep(sweep, seeds, memories)
    lengths = np.array([len(d.x) for d in valid])
    seconds = np.concatenate([np.asarray(d.t, dtype=np.float64) - d.t[0] for d in valid])
    demo_of_row = np.repeat(np.arange(len(valid)), lengths)
    pivots, demo = shared_pivots(lengths, memories[-1], stride, int(cfg.step))
    if pivots.size == 0:
        raise ValueError(f"no held-out demonstration is longer than N = {memories[-1]} network steps "
                         f"({(memories[-1] + 1) * stride} recorded steps)")
    used = np.unique(demo)
    rows, demo_rows, time_rows, over_time = [], [], [], {}
    shared, own, carried_early = ({s: {} for s in seeds} for _ in range(3))
    for (s, n), payload in payloads.items():
        model = model_from_payload(payload, cfg.device)
        # every step the model's own N allows, on its training windows; the shared pivots are among them
        window = np.full(lengths.sum(), np.nan)
        allowed = shared_pivots(lengths, n, stride, 1)[0]
        window[allowed] = pivot_losses(model, n, valid, allowed)
        per_demo = demo_means(window[pivots], demo, len(valid))[used]
        shared[s][n] = float(per_demo.mean())  # demos weighted alike, as the training sampler draws them
        curve = payload.get("curve") or []
        own[s][n] = min((r["eval_loss"] for r in curve), default=float("nan"))
        rows.append([s, n, shared[s][n], own[s][n], curve[-1]["eval_loss"] if curve else float("nan")])
        demo_rows += [[s, n, int(d), float(v)] for d, v in zip(used, per_demo)]
        # closed loop's view: the state carried from each demo's start, against the windows the model trained on
        carried = carried_losses(model, valid)
        early = np.isfinite(carried) & (seconds < closed_loop_s)
        carried_early[s][n] = float(np.nanmean(demo_means(carried[early], demo_of_row[early], len(valid))))
        horizon = max(closed_loop_s, float(cfg.plot_s))
        (c_mean, c_count), (w_mean, _) = _by_second(carried, seconds, horizon), _by_second(window, seconds, horizon)
        over_time[s, n] = {"second": np.arange(len(c_mean)), "carried": c_mean, "window": w_mean}
        time_rows += [[s, n, k, c, w, int(m)] for k, (c, w, m) in enumerate(zip(c_mean, w_mean, c_count))]
        print(f"seed {s} N={n}: shared {shared[s][n]:.3f}, own best {own[s][n]:.3f}, carried over the first "
              f"{closed_loop_s:g} s {carried_early[s][n]:.3f}", flush=True)
    write_csv(out / "shared_loss.csv", ["seed", "memory", "loss", "own_best_loss", "own_final_loss"], rows)
    write_csv(out / "demo_losses.csv", ["seed", "memory", "demo", "loss"], demo_rows)
    write_csv(out / "over_time.csv", ["seed", "memory", "second", "carried_loss", "window_loss", "steps"], time_rows)
    _plot(memories, shared, own, out / "shared_loss.png")
    _plot_over_time(memories, over_time, closed_loop_s, out / "carried_loss.png")
    mean = lambda by_seed: {str(n): float(np.mean([by_seed[s][n] for s in seeds])) for n in memories}  # noqa: E731
    results = {"sweep": str(sweep), "seeds": seeds, "memories": memories, "stride": stride, "step": int(cfg.step),
               "pivots": int(pivots.size), "demos_used": int(used.size), "held_out_demos": len(valid),
               "loss": mean(shared), "own_best_loss": mean(own), "closed_loop_s": closed_loop_s,
               "carried_loss": mean(carried_early)}
    write_json(out / "results.json", results)
    print(json.dumps({k: results[k] for k in ("pivots", "demos_used", "loss", "carried_loss")}))


if __name__ == "__main__":
    main()
