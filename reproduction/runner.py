"""Run a plan's jobs one after another as subprocesses, skipping finished ones, with a log per job."""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from assembly_common.results import write_json
from reproduction.plan import ROOT, Job, gather_command
from reproduction.version import code_version

#: written into a job's folder when it finishes: the commit of the code that ran it and its wall time
RECORD_FILE = "reproduce_job.json"


@dataclass
class Outcome:
    """What happened to one job: ``status`` is done (already there), ran, or failed (see ``log``)."""

    job: Job
    status: str
    wall_s: float
    log: Path

    @property
    def record(self) -> dict:
        """``{"commit", "wall_s", "runs"}``: the last commit that ran the job, the wall time of all its runs and
        each run's ``{"commit", "wall_s"}`` (a seed added to a sweep is a second run); empty if none recorded."""
        path = self.job.out / RECORD_FILE
        return json.loads(path.read_text()) if path.is_file() else {}


def _record_run(path: Path, commit: str, wall_s: float) -> None:
    """Add one finished run to the job's record, keeping the runs before it (a sweep that gained seeds)."""
    old = json.loads(path.read_text()) if path.is_file() else {}
    runs = old.get("runs") or ([{"commit": old["commit"], "wall_s": old["wall_s"]}] if old else [])
    runs.append({"commit": commit, "wall_s": round(wall_s, 1)})
    write_json(path, {"commit": commit, "wall_s": round(sum(r["wall_s"] for r in runs), 1), "runs": runs})


def run_jobs(jobs: Sequence[Job], logs: Path, limit_s: float, progress: bool = True) -> list[Outcome]:
    """Run every job of ``jobs`` that is not done; a failing job is logged and the others still run.

    Sweeps are gathered (``plot_sweep.py --limit limit_s``) after their multirun. Each job's stdout and
    stderr go to ``logs/<name>.log``. Returns one :class:`Outcome` per job, in order.
    """
    logs.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    outcomes = []
    version = code_version()
    bar = tqdm(jobs, desc="reproduce", unit="job", disable=not progress)
    for job in bar:
        log = logs / f"{job.name}.log"
        if job.done:
            outcomes.append(Outcome(job, "done", 0.0, log))
            continue
        bar.set_postfix_str(job.name)
        t0 = time.perf_counter()
        commands = [job.command()]
        if job.marker == "sweep.csv":
            commands.append(gather_command(job, limit_s))
        ok = True
        with open(log, "w") as fh:
            for cmd in commands:
                fh.write("$ " + " ".join(cmd) + "\n")
                fh.flush()
                rc = subprocess.run(cmd, cwd=ROOT, env=env, stdout=fh, stderr=subprocess.STDOUT).returncode
                if rc != 0:
                    fh.write(f"exit status {rc}\n")
                    ok = False
                    break
        if ok and job.done:
            _record_run(job.out / RECORD_FILE, version, time.perf_counter() - t0)
        outcomes.append(Outcome(job, "ran" if ok and job.done else "failed", time.perf_counter() - t0, log))
    return outcomes
