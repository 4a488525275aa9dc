"""Fuzz the batched simulator on every task and report env-substeps, rate, flags and any violation.

    python scripts/fuzz_sim.py                                  # 4 tasks x 1024 worlds x 250 frames (2e6 substeps)
    python scripts/fuzz_sim.py --worlds 4096 --frames 6200 --rounds 1   # the 1e8 run (4 tasks, 2 substeps)
    python scripts/fuzz_sim.py --worlds 64 --frames 5 --tasks peg_in_hole   # smoke

Random wrenches up to and beyond the limits, random poses near and inside the parts, random parameters
within their validated ranges, NaN/inf injections and resets (warp_assembly.fuzz). Fails (exit 1) on a
non-finite value escaping or on cross-world contamination (witness worlds simulated alone must match
the batch bit for bit). Writes fuzz.json and fuzz.png (substeps/s and flagged worlds per task) to --out;
the last stdout line is the JSON summary.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from assembly_common.atomic_io import atomic_write, atomic_write_text  # noqa: E402
from warp_assembly.fuzz import FuzzFailure, fuzz_task, task_from_config  # noqa: E402

TASKS = ["peg_in_hole", "toy_brick", "satellite_cube", "mesh_pair"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=TASKS)
    ap.add_argument("--worlds", type=int, default=1024)
    ap.add_argument("--frames", type=int, default=250)
    ap.add_argument("--rounds", type=int, default=1, help="independent runs per task (new parameters each)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--out", type=Path, default=Path("outputs/fuzz_sim") / time.strftime("%Y-%m-%d_%H-%M-%S"))
    a = ap.parse_args()
    reports, failure = [], None
    t0 = time.perf_counter()
    for name in a.tasks:
        task = task_from_config(name)
        for r in range(a.rounds):
            try:
                rep = fuzz_task(task, a.worlds, a.frames, seed=a.seed * 1000 + r * 10 + TASKS.index(name),
                                threads=a.threads)
            except FuzzFailure as exc:
                failure = str(exc)
                print(f"FAIL {exc}", flush=True)
                break
            reports.append(rep)
            print(f"{name:15s} round {r}: {rep.substeps:.3g} substeps in {rep.wall_s:.1f} s "
                  f"({rep.substeps_per_s:.3g}/s), flagged {rep.flagged}, {rep.nan_injections} NaN/inf wrenches",
                  flush=True)
        if failure:
            break
    total = sum(r.substeps for r in reports)
    fuzz_wall = sum(r.wall_s for r in reports)
    summary = {"substeps": total, "fuzz_wall_s": round(fuzz_wall, 2), "wall_s": round(time.perf_counter() - t0, 2),
               "substeps_per_s": total / fuzz_wall if fuzz_wall else None, "failure": failure,
               "tasks": [{**r.__dict__, "substeps_per_s": r.substeps_per_s} for r in reports]}
    a.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(a.out / "fuzz.json", json.dumps(summary, indent=2))
    if reports:
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
        names = [f"{r.task}\n#{i}" for i, r in enumerate(reports)]
        ax1.bar(names, [r.substeps_per_s for r in reports])
        ax1.set(ylabel="env-substeps / s", title=f"fuzz rate ({a.worlds} worlds, witnesses checked each frame)")
        kinds = sorted({k for r in reports for k in r.flagged})
        bottom = [0] * len(reports)
        for kind in kinds:
            vals = [r.flagged.get(kind, 0) for r in reports]
            ax2.bar(names, vals, bottom=bottom, label=kind)
            bottom = [b + v for b, v in zip(bottom, vals)]
        ax2.set(ylabel="worlds flagged (all resets)", title=f"{total:.3g} substeps, no escape" if not failure
                else "FAILED")
        ax2.legend(fontsize=7)
        for ax in (ax1, ax2):
            ax.tick_params(axis="x", labelsize=7)
        fig.tight_layout()
        atomic_write(a.out / "fuzz.png", lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    print(json.dumps({k: summary[k] for k in ("substeps", "fuzz_wall_s", "substeps_per_s", "failure")}))
    return 1 if failure else 0


if __name__ == "__main__":
    sys.exit(main())
