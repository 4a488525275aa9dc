"""A chapter-5.1 sweep (``configs/sweep/``) gathered into one CSV and one figure (Fig. 5.4-5.7 layout).

Every job folder of a multirun holds results.json (``skill_model.jobs.eval_job`` with ``train_first=true``),
curve.csv and rollouts.csv; :func:`gather_sweep` reads them all and writes sweep.csv (one row per job: the
swept overrides, parameters, final/best held-out loss, success rate, median time for each time limit,
unstable rollouts) and sweep.png (top: held-out learning curves; bottom: boxplots of the final goal
distance with the success rate above each box).
"""

from __future__ import annotations

import csv
import json
import textwrap
from pathlib import Path

import numpy as np

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv

IGNORED_OVERRIDES = ("dataset", "hydra.")


def job_label(job: Path) -> str:
    """The job's swept overrides (from .hydra/overrides.yaml), without the dataset path."""
    path = job / ".hydra" / "overrides.yaml"
    if not path.is_file():
        return job.name
    lines = [ln.strip()[2:] for ln in path.read_text().splitlines() if ln.strip().startswith("- ")]
    kept = [ln for ln in lines if not ln.lstrip("+~").startswith(IGNORED_OVERRIDES)]
    return " ".join(kept) or job.name


def read_csv(path: Path) -> list[dict]:
    """Rows of a CSV with a header, as dicts of strings."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def load_jobs(root: Path) -> list[dict]:
    """One dict per finished job below ``root``: label, results, curve rows, rollout rows (job order)."""
    jobs = []
    for res in sorted(root.rglob("results.json")):
        job = res.parent
        results = json.loads(res.read_text())
        missing = [n for n in ("curve.csv", "rollouts.csv") if not (job / n).is_file()]
        if missing or results.get("train") is None:
            raise FileNotFoundError(f"{job}: not a train+evaluate sweep job (missing {missing or 'train results'})")
        jobs.append({"dir": job, "label": job_label(job), "results": results,
                     "curve": read_csv(job / "curve.csv"), "rollouts": read_csv(job / "rollouts.csv")})
    if not jobs:
        raise FileNotFoundError(f"no job folders with results.json below {root}")
    # keep only the overrides that tell the jobs apart (the shared ones go to the title)
    tokens = [j["label"].split() for j in jobs]
    common = set.intersection(*(set(t) for t in tokens)) if len(jobs) > 1 else set()
    for j, t in zip(jobs, tokens):
        j["label"] = " ".join(x for x in t if x not in common) or j["label"]
        j["shared"] = " ".join(x for x in t if x in common)
    num = [j["dir"].name.split("_")[0] for j in jobs]
    if all(n.isdigit() for n in num):
        jobs = [j for _, j in sorted(zip(map(int, num), jobs), key=lambda p: p[0])]
    return jobs


def summary_rows(jobs: list[dict]) -> list[dict]:
    """One CSV row per job."""
    rows = []
    for j in jobs:
        r, t = j["results"], j["results"]["train"]
        row = {"job": j["dir"].name, "label": j["label"], "parameters": t["parameters"], "memory": t["memory"],
               "iterations": t["iterations"], "final_eval_loss": t["final_eval_loss"],
               "best_eval_loss": t["best_eval_loss"], "train_wall_s": t["wall_s"], "rollouts": r["rollouts"],
               "eval_wall_s": r["wall_s"]}
        for name, s in r["limits"].items():
            row[f"success_rate_{name}"] = s["success_rate"]
            row[f"median_time_s_{name}"] = s["median_time_s"]
            row[f"median_final_distance_mm_{name}"] = s["final_distance_mm"]["median"]
            row[f"unstable_{name}"] = s["unstable"]
        rows.append(row)
    return rows


def plot_sweep(jobs: list[dict], limit: str, path: Path, title: str) -> Path:
    """Top: held-out learning curves per job; bottom: final goal distance (mm) at ``limit`` with success rates."""
    plt = pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(max(6.0, 1.1 * len(jobs) + 2), 7))
    for j in jobs:
        it = [float(c["iteration"]) for c in j["curve"]]
        top.plot(it, [float(c["eval_loss"]) for c in j["curve"]], label=j["label"])
    top.set_xlabel("iteration")
    top.set_ylabel("held-out loss (NLL; MSE for head=mse)")
    top.legend(fontsize=7)
    shared = jobs[0].get("shared", "")
    top.set_title(title + ("\n" + "\n".join(textwrap.wrap(shared, 90)) if shared else ""), fontsize=8)
    column = f"final_distance_mm_{limit}"
    data = [np.array([float(r[column]) for r in j["rollouts"]]) for j in jobs]
    bottom.boxplot(data, sym="+")
    bottom.set_xticks(range(1, len(jobs) + 1), [j["label"] for j in jobs], rotation=30, fontsize=7)
    bottom.set_ylabel(f"distance to goal after {limit} [mm]")
    ymax = max(float(np.nanmax(d)) for d in data)
    for i, j in enumerate(jobs):
        rate = j["results"]["limits"][limit]["success_rate"]
        bottom.text(i + 1, ymax * 1.05 + 0.1, f"{100 * rate:.0f} %", ha="center", fontsize=8)
    bottom.set_ylim(0.0, ymax * 1.15 + 0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120, tight=False)


def gather_sweep(root: Path, limit_s: float | None = None) -> dict:
    """Write ``root``/sweep.csv and sweep.png for the sweep jobs below ``root``; returns the summary dict.

    ``limit_s`` picks the time limit of the boxplots (default: the longest evaluated). Raises
    ``FileNotFoundError`` when ``root`` holds no finished train+evaluate job, ``ValueError`` for a limit
    that was not evaluated.
    """
    jobs = load_jobs(root)
    limits = list(jobs[0]["results"]["limits"])
    name = f"{limit_s:g}s" if limit_s is not None else max(limits, key=lambda s: float(s[:-1]))
    if name not in limits:
        raise ValueError(f"time limit {limit_s} was not evaluated; available: {limits}")
    rows = summary_rows(jobs)
    write_csv(root / "sweep.csv", list(rows[0]), [list(r.values()) for r in rows])
    plot_sweep(jobs, name, root / "sweep.png", root.parent.name)
    return {"jobs": len(jobs), "limit": name, "csv": str(root / "sweep.csv"), "png": str(root / "sweep.png"),
            "success_rate": {r["label"]: r[f"success_rate_{name}"] for r in rows}}
