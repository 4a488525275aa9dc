"""Gather a chapter-5.1 sweep (configs/sweep/) into one CSV and one figure (Fig. 5.4-5.7 layout).

    python scripts/plot_sweep.py multirun/sweep_k/2026-01-01_12-00-00 [--limit 12]

Reads every job folder below MULTIRUN_DIR that holds results.json (from scripts/eval_skill.py with
train_first=true), curve.csv and rollouts.csv. Writes into MULTIRUN_DIR: sweep.csv (one row per job: the
swept overrides, parameters, final/best held-out loss, success rate, median time for each time limit,
unstable rollouts) and sweep.png (top: held-out learning curves; bottom: boxplots of the final goal
distance at ``--limit`` s with the success rate above each box). The last stdout line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from skill_model.sweeps import gather_sweep


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("multirun_dir", type=Path)
    ap.add_argument("--limit", type=float, default=None, help="time limit (s) of the boxplots; default: the longest")
    args = ap.parse_args(argv)
    root = args.multirun_dir.resolve()
    if not root.is_dir():
        raise SystemExit(f"MULTIRUN_DIR {root} is not a folder")
    try:
        out = gather_sweep(root, args.limit)
    except ValueError as exc:
        raise SystemExit(f"--limit: {exc}") from exc
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
