"""Replay assembly worlds in Rerun: an ``.rrd`` recording, or demonstrations from a dataset.

    python scripts/replay.py outputs/simulate/.../simulation.rrd          # open it in the viewer
    python scripts/replay.py --dataset demos.h5 --demos 0 1 2 --out demos.rrd [--spawn]
    python scripts/replay.py --dataset demos.h5 --first 16 --out demos.rrd

Demonstrations of different lengths are padded with their last pose. The task geometry comes from the
dataset's ``env_args`` (``env_name`` and, if present, ``env_kwargs["task_kwargs"]``) unless
``--task``/``--task-kwargs`` are given.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys

import numpy as np


def open_viewer(path: str) -> None:
    exe = shutil.which("rerun")
    if exe is None:
        raise SystemExit("the `rerun` viewer executable is not on PATH (it ships with rerun-sdk)")
    subprocess.Popen([exe, path])


def demos_to_rrd(dataset: str, out: str, demos: list[int] | None, first: int | None, task_name: str | None,
                 task_kwargs: dict | None) -> str:
    from warp_assembly.dataset import load_demos
    from warp_assembly.tasks.library import make_task
    from warp_assembly.viz.rerun_log import record_batch

    ds = load_demos(dataset)
    n = len(ds.demos)
    idx = list(range(min(first or n, n))) if demos is None else demos
    bad = [i for i in idx if not 0 <= i < n]
    if bad:
        raise SystemExit(f"demo indices {bad} out of range: {dataset} holds {n} demonstrations")
    env_kwargs = ds.env_args.get("env_kwargs", {})
    name = task_name or ds.env_args.get("env_name")
    kwargs = task_kwargs if task_kwargs is not None else env_kwargs.get("task_kwargs", {})
    task = make_task(name, **kwargs)
    T = max(len(ds.demos[i].x) for i in idx)
    x = np.stack([np.concatenate([ds.demos[i].x, np.repeat(ds.demos[i].x[-1:], T - len(ds.demos[i].x), 0)])
                  for i in idx], axis=1)
    dt = float(np.median(np.diff(ds.demos[idx[0]].t))) if len(ds.demos[idx[0]].t) > 1 else 0.01
    return record_batch(out, task, x, dt, labels=[ds.keys[i] for i in idx], application_id="demonstrations")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recording", nargs="?", help="an .rrd file to open in the viewer")
    ap.add_argument("--dataset", help="HDF5 dataset (robomimic layout) to replay")
    ap.add_argument("--demos", type=int, nargs="*", help="demo indices (default: --first or all)")
    ap.add_argument("--first", type=int, help="replay the first N demos")
    ap.add_argument("--out", default="replay.rrd", help="output .rrd for --dataset")
    ap.add_argument("--task", help="task name overriding the dataset's env_name")
    ap.add_argument("--task-kwargs", type=json.loads, help="task kwargs as JSON")
    ap.add_argument("--spawn", action="store_true", help="open the written recording in the viewer")
    a = ap.parse_args(argv)
    if a.dataset:
        path = demos_to_rrd(a.dataset, a.out, a.demos, a.first, a.task, a.task_kwargs)
        print(f"wrote {path}")
        if a.spawn:
            open_viewer(path)
    elif a.recording:
        if not os.path.isfile(a.recording):
            raise SystemExit(f"no such recording: {a.recording}")
        open_viewer(a.recording)
    else:
        ap.print_help()
        sys.exit(2)


if __name__ == "__main__":
    main()
