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

from warp_assembly.viz.rerun_log import demos_to_rrd


def open_viewer(path: str) -> None:
    exe = shutil.which("rerun")
    if exe is None:
        raise SystemExit("the `rerun` viewer executable is not on PATH (it ships with rerun-sdk)")
    subprocess.Popen([exe, path])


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
        try:
            path = demos_to_rrd(a.dataset, a.out, a.demos, a.first, a.task, a.task_kwargs)
        except ValueError as exc:
            raise SystemExit(str(exc)) from exc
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
