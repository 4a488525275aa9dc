"""Fig. 5.14: execution time of each mapping for ``q_ddot = □ f`` with ``f = 1`` at random ``q``, batch size 1
and batched."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tqdm import tqdm

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv, write_json

from ..fused import FusedFD
from ..mappings import mapping_label
from ..robot import load_robot
from .common import build_mappings


def _default_mappings() -> list[dict]:
    return [{"name": "ji"}, {"name": "jt"}, {"name": "dls", "alpha": 0.1}, {"name": "sdls"},
            {"name": "fd", "gamma": 10.0}]


@dataclass
class TimingConfig:
    """Attributes: robots; ``n_single`` batch-1 tests per mapping (new random ``q`` each); ``batch`` size and
    ``batch_repeats`` of the batched tests; ``fused_gamma`` for the fused Warp FD entry (``None`` skips it);
    ``seed``; ``torch_threads`` used during the run (``None`` keeps torch's setting; restored afterwards);
    mapping entries (torch reference path)."""

    robots: list[str] = field(default_factory=lambda: ["ur10", "lwa4p", "kr16_2"])
    n_single: int = 2000
    batch: int = 100_000
    batch_repeats: int = 7
    fused_gamma: float | None = 10.0
    seed: int = 0
    torch_threads: int | None = None
    mappings: list[dict] = field(default_factory=_default_mappings)


def _time_calls(fn, args_list) -> list[float]:
    fn(*args_list[0])  # warm-up
    out = []
    for args in args_list:
        t0 = time.perf_counter()
        fn(*args)
        out.append(time.perf_counter() - t0)
    return out


def run(cfg: TimingConfig, out_dir: Path) -> dict:
    """Run the study; writes ``timing.csv``, ``timing_<robot>.png`` and ``results.json`` (medians in µs)."""
    previous = torch.get_num_threads()
    if cfg.torch_threads is not None:
        torch.set_num_threads(cfg.torch_threads)
    try:
        return _run(cfg, Path(out_dir))
    finally:
        torch.set_num_threads(previous)


def _run(cfg: TimingConfig, out_dir: Path) -> dict:
    mappings = build_mappings(cfg.mappings)
    results = {"study": "fig_5_14_timing", "n_single": cfg.n_single, "batch": cfg.batch,
               "torch_threads": torch.get_num_threads(), "robots": {}}
    rows = []
    for r_idx, name in enumerate(cfg.robots):
        robot = load_robot(name)
        gen = torch.Generator().manual_seed(cfg.seed + r_idx)
        q1 = robot.sample_configurations(cfg.n_single, gen)
        qb = robot.sample_configurations(cfg.batch, gen)
        f1 = torch.ones(1, 6, dtype=robot.dtype, device=robot.device)
        fb = torch.ones(cfg.batch, 6, dtype=robot.dtype, device=robot.device)
        entries = [(mapping_label(m), robot.mapping(m.name, **_params(m)).joint_acceleration) for m in mappings]
        if cfg.fused_gamma is not None:
            from ..virtual_model import VirtualModel

            fused = FusedFD(robot, VirtualModel(float(cfg.fused_gamma)))
            entries.append((f"FD γ={cfg.fused_gamma:g} (fused)", fused.joint_acceleration))
        samples = {}
        with torch.no_grad():
            for label, fn in tqdm(entries, desc=f"{name} timing", leave=False):
                single = [1e6 * t for t in _time_calls(fn, [(q1[i:i + 1], f1) for i in range(cfg.n_single)])]
                batched = [1e6 * t / cfg.batch for t in _time_calls(fn, [(qb, fb)] * cfg.batch_repeats)]
                samples[label] = (single, batched)
                rows += [[name, label, "batch_1", v] for v in single]
                rows += [[name, label, f"batch_{cfg.batch}", v] for v in batched]
        png = plot_timing(name, cfg.batch, samples, out_dir / f"timing_{name}.png")
        results["robots"][name] = {
            "png": png.name,
            "median_us_batch_1": {k: float(torch.tensor(v[0]).median()) for k, v in samples.items()},
            "median_us_per_config_batched": {k: float(torch.tensor(v[1]).median()) for k, v in samples.items()},
        }
    write_csv(out_dir / "timing.csv", ["robot", "mapping", "mode", "us_per_config"], rows)
    write_json(out_dir / "results.json", results)
    return results


def _params(mapping) -> dict:
    from dataclasses import asdict

    return asdict(mapping)


def plot_timing(robot_name: str, batch: int, samples: dict, path: Path) -> Path:
    """Horizontal boxplots of µs per configuration, batch 1 (left) and batched (right)."""
    plt = pyplot()

    labels = list(samples)
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.55 * len(labels) + 1.6), sharey=True)
    for ax, idx, title in ((axes[0], 0, "batch size 1 (µs per call)"), (axes[1], 1, f"batch {batch} (µs per config)")):
        ax.boxplot([samples[k][idx] for k in labels], orientation="horizontal", showfliers=True,
                   flierprops=dict(markersize=2, alpha=0.3), medianprops=dict(color="k"))
        ax.set_xscale("log")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", axis="x", alpha=0.3)
    axes[0].set_yticks(range(1, len(labels) + 1), labels)
    fig.suptitle(f"{robot_name}: execution time of q̈ = □ f (Fig. 5.14), torch {torch.get_num_threads()} threads")
    return save_figure(fig, path)
