"""Run a plan's jobs one after another as subprocesses, skipping finished ones, with a log per job."""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from itertools import groupby
from dataclasses import dataclass, replace
from pathlib import Path

from tqdm import tqdm

from assembly_common.results import write_json
from reproduction.plan import ROOT, Job, SeededMultirun, check_needs
from reproduction.version import code_version

#: written into a job's folder when it finishes: the commit of the code that ran it and its wall time
RECORD_FILE = "reproduce_job.json"


@dataclass
class Outcome:
    """What happened to one job: ``status`` is done (already there), ran, failed (see ``log``), or pending (not
    run this time, not done)."""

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


def _record_run(path: Path, commit: str, wall_s: float, definition: list[str] | None = None) -> None:
    """Add one finished run to the job's record, keeping the runs before it (a sweep that gained seeds), and
    what the job computes (:meth:`reproduction.plan.Job.definition`)."""
    old = json.loads(path.read_text()) if path.is_file() else {}
    runs = old.get("runs") or ([{"commit": old["commit"], "wall_s": old["wall_s"]}] if old else [])
    runs.append({"commit": commit, "wall_s": round(wall_s, 1)})
    record = {"commit": commit, "wall_s": round(sum(r["wall_s"] for r in runs), 1), "runs": runs}
    definition = definition if definition is not None else old.get("definition")
    write_json(path, {**record, **({"definition": definition} if definition is not None else {})})


def changed_jobs(jobs: Sequence[Job]) -> dict[str, tuple[list[str], list[str]]]:
    """The jobs whose record says they computed something else than the plan now asks for (the size's config
    changed since they ran): ``{name: (arguments only recorded, arguments only planned)}``. A record made
    before runs recorded their definition is taken as it is."""
    changed = {}
    for job in jobs:
        path = job.out / RECORD_FILE
        recorded = json.loads(path.read_text()).get("definition") if path.is_file() else None
        now = job.definition()
        if recorded is not None and recorded != now:
            changed[job.name] = ([a for a in recorded if a not in now], [a for a in now if a not in recorded])
    return changed


def run_jobs(jobs: Sequence[Job], logs: Path, limit_s: float, progress: bool = True,
             parallel_sweeps: int = 1, on_progress: Callable[[Job], object] | None = None,
             poll_s: float = 60.0) -> list[Outcome]:
    """Run every job of ``jobs`` that is not done; a failing job is logged and the others still run.

    Sweeps are gathered (``plot_sweep.py --limit limit_s``) after their multirun. Each job's stdout and
    stderr go to ``logs/<name>.log``. Consecutive seeded multiruns (the section-5.1 sweeps and teachers) run
    ``parallel_sweeps`` at a time: 1 here, where each multirun already fills the cores; on a cluster launcher,
    where a multirun only waits on its array, as many as there are sweeps. A job starts when the jobs it
    ``needs`` have finished, and is not run (failed, its log says why) where one of them failed; a need that is
    not in ``jobs`` is taken as done. ``on_progress(job)`` is called every
    ``poll_s`` seconds while a job runs and once more when it has run to done (the results archive,
    :func:`reproduction.archive.archive_job`, which keeps a sweep's models as they finish: a kill then loses
    only the models in progress). Returns one :class:`Outcome` per job, in order.
    """
    if parallel_sweeps < 1:
        raise ValueError(f"parallel_sweeps must be at least 1, got {parallel_sweeps}")
    names = {job.name for job in jobs}  # a need outside this run (`only`) is done or none of its business
    check_needs([replace(job, needs=tuple(n for n in job.needs if n in names)) for job in jobs])
    logs.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    version = code_version()
    outcomes = []
    started: dict[str, Future] = {}
    bar = tqdm(total=len(jobs), desc="reproduce", unit="job", disable=not progress)

    def run(job: Job) -> Outcome:
        # each need was submitted before this job, so it runs already or is ahead in the queue: no deadlock
        failed = [n for n in job.needs if n in started and started[n].result().status == "failed"]
        if failed:
            log = logs / f"{job.name}.log"
            log.write_text(f"not run: it reads the files of {', '.join(failed)}, which failed\n")
            return Outcome(job, "failed", 0.0, log)
        bar.set_postfix_str(job.name)
        outcome = _run_job(job, logs, limit_s, env, version, on_progress, poll_s)
        if outcome.status == "ran" and on_progress is not None:
            on_progress(job)
        return outcome

    for seeded, group in groupby(jobs, key=lambda job: isinstance(job, SeededMultirun)):
        # threads only wait on the subprocesses (and a job on its needs); outcomes in the plan's order
        with ThreadPoolExecutor(parallel_sweeps if seeded else 1) as pool:
            group = list(group)
            for job in group:
                started[job.name] = pool.submit(run, job)
            for job in group:
                outcomes.append(started[job.name].result())
                bar.update()
    bar.close()
    return outcomes


def _run_job(job: Job, logs: Path, limit_s: float, env: dict, version: str,
             on_progress: Callable[[Job], object] | None = None, poll_s: float = 60.0) -> Outcome:
    """One job: skipped when done, else its command (and a sweep's gather) with the output in its log,
    ``on_progress(job)`` every ``poll_s`` seconds while it runs."""
    log = logs / f"{job.name}.log"
    if job.done:
        return Outcome(job, "done", 0.0, log)
    marker = job.out / job.marker if job.same_on_rerun else None
    before = json.loads(marker.read_text()) if marker is not None and marker.is_file() else None
    t0 = time.perf_counter()
    ok = True
    with open(log, "w") as fh:
        for cmd in job.commands(limit_s):
            fh.write("$ " + " ".join(cmd) + "\n")
            fh.flush()
            with subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=fh, stderr=subprocess.STDOUT) as proc:
                while True:
                    try:
                        rc = proc.wait(timeout=poll_s)
                        break
                    except subprocess.TimeoutExpired:
                        if on_progress is not None:
                            on_progress(job)
            if rc != 0:
                fh.write(f"exit status {rc}\n")
                ok = False
                break
    if ok and before is not None:
        after = json.loads(marker.read_text())
        changed = {k: (before.get(k), after.get(k)) for k in job.same_on_rerun if before.get(k) != after.get(k)}
        if changed:
            raise RuntimeError(f"{job.name} ran again (its {', '.join(map(str, job.products))} was missing) and came "
                               f"out otherwise: {changed} (before, now); the finished jobs after it were made from "
                               "what it made before, so nothing more runs. Another machine or version of the code "
                               "records differently: start this size afresh (another out and archive).")
    if ok and job.done:
        _record_run(job.out / RECORD_FILE, version, time.perf_counter() - t0, job.definition())
    return Outcome(job, "ran" if ok and job.done else "failed", time.perf_counter() - t0, log)
