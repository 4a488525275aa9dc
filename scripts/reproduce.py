"""Regenerate chapter 5 of the thesis: every experiment, then one results page with verdicts.

    python scripts/reproduce.py                          # size=smoke: minutes, tests the pipeline
    python scripts/reproduce.py size=reduced docs=docs   # trends; writes docs/results.md + docs/figures/results/
    python scripts/reproduce.py size=full docs=docs only=[]   # no jobs: the page of what is there (docs/results_full.md)
    python scripts/reproduce.py size=full launcher=submitit_slurm   # the issue's full size, on a cluster

Jobs (``reproduction/plan.py``): the toy-brick demonstrations, the section-5.1 sweeps (Hydra multiruns,
``launcher`` picks joblib, submitit or ray), the section-5.2 studies and experiments and the section-5.3
skill controllers, each into ``out/<section>/<name>``; a relaunch skips finished jobs. A size with an ``archive``
(reduced, full: ``results/<size>``) copies each finished job's small files there (``reproduction/archive.py``) and
starts a fresh ``out`` from them, so a size run over several machines resumes where the last one stopped. Writes
``out/results.md`` (and, with ``docs=docs``, the size's ``docs_page`` in ``docs/`` with its figures in
``docs/figures/<page name>/``), ``out/findings.json`` and the logs; the
last stdout line is one JSON object {"size", "findings", "verdicts", "failed", "wall_s"}.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, OmegaConf

from assembly_common.results import write_json
from assembly_common.warp_runtime import init_warp
from reproduction.archive import archive_job, restore
from reproduction.findings import all_findings
from reproduction.plan import make_plan, sweep_names, training_session_drained
from reproduction.report import write_report
from reproduction.runner import Outcome, changed_jobs, run_jobs


@hydra.main(config_path="../configs", config_name="reproduce", version_base=None)
def main(cfg: DictConfig) -> None:
    init_warp(bool(cfg.get("verbose", False)))
    t0 = time.perf_counter()
    if cfg.size not in cfg.sizes:
        raise ValueError(f"size must be one of {list(cfg.sizes)}, got {cfg.size!r}")
    size = OmegaConf.to_container(cfg.sizes[cfg.size], resolve=True)
    out = Path(to_absolute_path(str(cfg.out)))
    archive = Path(to_absolute_path(str(size["archive"]))) if size.get("archive") else None
    if archive is not None:
        restored = restore(archive, out)
        if restored:
            print(f"restored {restored} files from the results archive {archive}")
    plan = make_plan(size, out, launcher=str(cfg.launcher), n_jobs=int(cfg.n_jobs), threads=int(cfg.threads))
    changed = changed_jobs(plan)
    if changed:  # their files would stand for results of another config, here and on the page
        lines = "\n".join(f"  {name}: ran with {was} where the config now asks for {now}"
                           for name, (was, now) in changed.items())
        raise ValueError(f"jobs in {out} (or restored from {archive}) were run with other settings than "
                         f"sizes.{cfg.size} now gives:\n{lines}\nRestore those settings, or move the jobs' folders "
                         "(and their archive) aside to run them anew.")
    jobs = plan
    if cfg.only is not None:  # [] runs nothing: the page is written from the jobs already there
        names = {j.name for j in plan}
        unknown = set(cfg.only) - names
        if unknown:
            raise ValueError(f"only: no jobs {sorted(unknown)}; the plan has {sorted(names)}")
        jobs = [j for j in plan if j.name in set(cfg.only)]
    ran = run_jobs(jobs, out / "logs", limit_s=float(size["eval"]["time_limits"][0]), progress=bool(cfg.progress),
                   parallel_sweeps=int(cfg.parallel_sweeps),
                   on_progress=None if archive is None else (lambda job: archive_job(job, out, archive)))
    # the page lists every job of the size: those left out by `only` as done or pending
    by_name = {o.job.name: o for o in ran}
    outcomes = [by_name.get(j.name) or Outcome(j, "done" if j.done else "pending", 0.0, out / "logs" / f"{j.name}.log")
                for j in plan]
    if archive is not None:  # also what finished in a run this one did not start (another process, a kill)
        for job in plan:
            archive_job(job, out, archive)
    findings = all_findings(out, size["sweep_families"],
                            unfinished={o.job.name for o in outcomes if o.status in ("failed", "pending")},
                            training_drained=training_session_drained(size["record"]),
                            sweeps={family: sweep_names(size, family) for family in size["sweep_families"]})
    command = " ".join(["python scripts/reproduce.py", *sys.argv[1:]])
    wall = time.perf_counter() - t0
    workers = int(cfg.n_jobs) if cfg.launcher == "joblib" else 1
    pages = [write_report(findings, outcomes, out / "results.md", cfg.size, size, command, wall_s=wall, workers=workers)]
    if cfg.docs:
        docs = Path(to_absolute_path(str(cfg.docs)))
        page = Path(size.get("docs_page", "results.md"))
        pages.append(write_report(findings, outcomes, docs / page, cfg.size, size, command,
                                  figures_dir=docs / "figures" / page.stem, wall_s=wall, workers=workers))
    write_json(out / "findings.json", [{**asdict(f), "figures": [str(p) for p in f.figures]} for f in findings])
    failed = [o.job.name for o in outcomes if o.status == "failed"]
    verdicts = {v: sum(f.verdict == v for f in findings) for v in sorted({f.verdict for f in findings})}
    for o in outcomes:
        print(f"{o.job.name:28s} {o.status:7s} {o.wall_s:7.0f} s  {o.log if o.status == 'failed' else ''}")
    print(f"results: {', '.join(map(str, pages))}")
    print(json.dumps({"size": cfg.size, "findings": len(findings), "verdicts": verdicts, "failed": failed,
                      "wall_s": round(wall, 1)}))
    if failed:
        sys.exit(1)


if __name__ == "__main__":
    main()
