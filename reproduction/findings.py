"""The thesis' chapter-5 findings, what this code measures for each, and a verdict.

Each ``check_*`` reads the finished jobs' files (results.json, rollouts.csv, curve.csv) below a
reproduction folder and returns :class:`Finding` s: the thesis' statement, ours with 95 % intervals
(:func:`reproduction.stats.bootstrap_rate` over starts and training seeds), and a verdict:

- ``holds``: every part of the statement is supported (intervals separated where it claims a difference),
- ``partly``: some parts are, ``does not``: none is,
- ``inconclusive``: nothing succeeded at this size, so success comparisons say nothing,
- ``not run``: the job's files are missing (or it failed), or one of the jobs it reads is unfinished — a sweep
  stopped half-way would give a verdict on fewer seeds or settings than the size's.

The rule behind every verdict is written next to it in ``evidence``.
"""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reproduction.figures import plot_sweep_summary
from reproduction.plan import CONTROLLERS, EXPERIMENTS, STUDIES, SWEEPS
from reproduction.stats import Rate, bootstrap_rate, spearman
from skill_model.plateaus import first_passage, plot_stall_profile, read_distance_curves, stall_profile

VERDICTS = ("holds", "partly", "does not", "inconclusive", "not run")


@dataclass
class Finding:
    """One row of the results table."""

    key: str
    section: str
    figure: str
    thesis: str
    ours: str = "—"
    verdict: str = "not run"
    evidence: str = ""
    figures: list[Path] = field(default_factory=list)
    jobs: tuple[str, ...] = ()  # the plan's jobs whose files decide the verdict (reproduction/plan.py's names)


@dataclass
class SweepJob:
    """One trained-and-evaluated model of a section-5.1 sweep."""

    value: str
    seed: int
    best_loss: float
    curve: list[dict]
    success: dict[str, np.ndarray]  # limit ("12s") -> (R,) bool, the reported mixed starts
    variants: dict[str, dict[str, np.ndarray]]  # variant name -> limit -> (R,) bool
    wrench: dict | None = None  # results.json's "wrench" (skill_model.evaluation.WrenchStats.summary), if recorded
    units: int | None = None  # the trained model's LSTM (or GRU, MLP) units


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _overrides(job_dir: Path) -> dict[str, str]:
    path = job_dir / ".hydra" / "overrides.yaml"
    out = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            line = line.strip()
            if line.startswith("- ") and "=" in line:
                k, v = line[2:].split("=", 1)
                out[k.lstrip("+~")] = v.strip().strip("'\"")
    return out


def _successes(rows: list[dict]) -> dict[str, np.ndarray]:
    limits = [k[len("success_"):] for k in rows[0] if k.startswith("success_")] if rows else []
    return {lim: np.array([r[f"success_{lim}"] == "True" for r in rows]) for lim in limits}


def load_sweep(sweep_dir: Path, key: str, trained: bool = True) -> list[SweepJob]:
    """Every finished job of a sweep folder, with the value of the swept ``key`` and its seed.

    ``trained=False`` also takes evaluations of models trained elsewhere (no ``train`` results: loss NaN, no curve).
    """
    jobs = []
    for res in sorted(sweep_dir.rglob("results.json")):  # seed_<s>/<value>/ (plan.SeededMultirun)
        d = res.parent
        results = json.loads(res.read_text())
        train = results.get("train")
        if (trained and train is None) or not (d / "rollouts.csv").is_file():
            continue
        ov = _overrides(d)
        # the job's own folder, not the absolute path results.json recorded (the run folder may have moved)
        variant_csv = {name: d / Path(v["rollouts_csv"]).name for name, v in (results.get("variants") or {}).items()}
        variants = {name: _successes(_read_csv(path)) for name, path in variant_csv.items() if path.is_file()}
        jobs.append(SweepJob(ov.get(key, "?"), int(ov.get("seed", results.get("seed", 0)) or 0),
                             float(train["best_eval_loss"]) if train else math.nan,
                             _read_csv(d / "curve.csv") if train else [],
                             _successes(_read_csv(d / "rollouts.csv")), variants, results.get("wrench"),
                             ((train or {}).get("model") or {}).get("units")))
    return jobs


def _shared_memory_loss(root: Path, family: str) -> dict[str, list[np.ndarray]]:
    """``{N: [per held-out demo loss (D,) per training seed]}`` of the memory sweep's models on shared pivots
    (``scripts/memory_loss.py``'s demo_losses.csv); empty when that job has not run."""
    path = root / "5.1" / f"memory_loss_{family}" / "demo_losses.csv"
    if not path.is_file():
        return {}
    rows = sorted(_read_csv(path), key=lambda r: (int(r["memory"]), int(r["seed"]), int(r["demo"])))
    by_model: dict[tuple[str, str], list[float]] = defaultdict(list)
    for row in rows:
        by_model[row["memory"], row["seed"]].append(float(row["loss"]))
    out: dict[str, list[np.ndarray]] = defaultdict(list)
    for (memory, _), losses in by_model.items():  # seeds and demos in the same order for every N: paired
        out[memory].append(np.array(losses))
    return dict(out)


def _carried_memory_evidence(root: Path, family: str, f: Finding) -> list[Path]:
    """Add to ``f``'s evidence the memory models' loss with the state carried from each held-out demo's start, as
    in closed loop (``scripts/memory_loss.py``); returns its figure, or nothing when that job has not run."""
    job = root / "5.1" / f"memory_loss_{family}"
    results = json.loads((job / "results.json").read_text()) if (job / "results.json").is_file() else {}
    carried = results.get("carried_loss")
    if not carried:
        return []
    f.evidence += (f" Scored with the encoder state carried from each held-out demo's start, as the skill runs in "
                   f"closed loop, the loss over the demos' first {results['closed_loop_s']:g} s is "
                   + ", ".join(f"N={n}: {v:.3f}" for n, v in carried.items())
                   + " (on the windows each N was trained on it falls with N: memory_loss).")
    return [p for p in (job / "carried_loss.png",) if p.is_file()]


def _loss_split_evidence(root: Path, family: str, sweep: str, values: list[str], f: Finding) -> list[Path]:
    """Add to ``f``'s evidence the sweep's held-out loss on pushing and on let-go steps apart
    (``scripts/loss_split.py``; context, not part of the verdict); returns its figure, or nothing when that job
    has not run or did not score this sweep."""
    job = root / "5.1" / f"loss_split_{family}"
    results = json.loads((job / "results.json").read_text()) if (job / "results.json").is_file() else {}
    summary = (results.get("sweeps") or {}).get(f"sweep_{sweep}_{family}")
    if not summary:
        return []
    models = {v: summary["models"][f"{sweep}_{v}"] for v in values if f"{sweep}_{v}" in summary["models"]}
    text = lambda kind: ", ".join(f"{v}: {m[kind]:.2f}" for v, m in models.items())  # noqa: E731
    f.evidence += (f" Split by label on the same {summary['pivots']} held-out steps (loss_split): on the "
                   f"{1 - summary['let_go_share']:.0%} where the person pushes {text('push_loss')}; on the "
                   f"{summary['let_go_share']:.0%} where they have let go (f_h = 0, scored near the σ floor) "
                   f"{text('let_go_loss')}.")
    numeric = [v for v in models if v.replace(".", "", 1).isdigit()]
    if len(numeric) == len(models) >= 3:
        f.evidence += (f" Spearman on the pushing steps: "
                       f"{spearman([float(v) for v in numeric], [models[v]['push_loss'] for v in numeric]):.2f}.")
    return [p for p in (job / "loss_split.png",) if p.is_file()]


def _by_value(jobs: Sequence[SweepJob]) -> dict[str, list[SweepJob]]:
    out: dict[str, list[SweepJob]] = defaultdict(list)
    for j in jobs:
        out[j.value].append(j)
    return dict(out)


def _rate(jobs: Sequence[SweepJob], limit: str, variant: str | None = None) -> Rate:
    return bootstrap_rate([(j.success if variant is None else j.variants.get(variant, {})).get(limit, np.array([]))
                           for j in jobs])


def _loss(jobs: Sequence[SweepJob]) -> float:
    return float(np.mean([j.best_loss for j in jobs]))


def _limits(jobs: Sequence[SweepJob]) -> tuple[str, str]:
    lims = sorted({lim for j in jobs for lim in j.success}, key=lambda s: float(s[:-1]))
    return lims[0], lims[-1]


def _verdict(parts: Sequence[bool]) -> str:
    return "holds" if all(parts) else ("partly" if any(parts) else "does not")


def _rates_text(rates: dict[str, Rate], label: str) -> str:
    return "; ".join(f"{label}={v}: {r}" for v, r in rates.items())


def _success_finding(f: Finding, rates: dict[str, Rate], parts: dict[str, bool], rule: str) -> Finding:
    f.ours = _rates_text(rates, f.key.split(":")[0].split("_")[0])
    if max(r.value for r in rates.values()) == 0.0:
        f.verdict, f.evidence = "inconclusive", "no model succeeded at this size. Rule: " + rule
    else:
        f.verdict = _verdict(list(parts.values()))
        f.evidence = "; ".join(f"{k}: {'yes' if v else 'no'}" for k, v in parts.items()) + ". Rule: " + rule
    return f


def _order(values: Sequence[str], key: str) -> list[str]:
    order = {"skill.features": ["x", "x_dot", "x,x_dot", "x,x_dot,f_h"],
             "train_mask": ["q0_q1", "q1_q2", "q2_q3", "q3_inf", "train"],
             "skill": ["lstm_mdn", "lstm_mse", "mlp_mdn", "gru_mdn"]}.get(key)
    if order:
        return [v for v in order if v in values] + [v for v in values if v not in order]
    return sorted(values, key=float)


def _summary_figure(sweep_dir: Path, title: str, key: str, values: list[str], groups: dict[str, list[SweepJob]]) -> Path:
    """``summary.png`` of a sweep: learning curves with seed bands, success with intervals per evaluation."""
    short, long = _limits([j for v in values for j in groups[v]])
    rates = {f"mixed {short}": {v: _rate(groups[v], short) for v in values},
             f"mixed {long}": {v: _rate(groups[v], long) for v in values}}
    for variant in sorted({name for v in values for j in groups[v] for name in j.variants}):
        rates[f"{variant} {short if variant == 'fixed' else long}"] = {
            v: _rate(groups[v], short if variant == "fixed" else long, variant) for v in values}
    curves = {v: [j.curve for j in groups[v]] for v in values}
    return plot_sweep_summary(title, key.split(".")[-1], values, curves, rates, sweep_dir / "summary.png")


def check_sweeps(root: Path, family: str, sweeps: Collection[str] | None = None) -> list[Finding]:
    """Section 5.1 (Fig. 5.4-5.7 and the baselines) for the sweeps of operator ``family``: those named in ``sweeps``
    (the size's, :func:`reproduction.plan.sweep_names`; None: every one)."""
    out = []
    tag = f" ({family} operators)"
    for name, (key, figure) in SWEEPS.items():
        if sweeps is not None and name not in sweeps:
            continue
        sweep_dir = root / "5.1" / f"sweep_{name}_{family}"
        job = (sweep_dir.name,)
        groups = _by_value(load_sweep(sweep_dir, key)) if sweep_dir.is_dir() else {}
        values = _order(list(groups), key)
        loss = {v: _loss(groups[v]) for v in values}
        all_jobs = [j for v in values for j in groups[v]]
        # the run folder also holds plot_sweep's sweep.png (per-job curves and final-distance boxplots)
        png = [_summary_figure(sweep_dir, f"{figure}: {name} sweep{tag}", key, values, groups)] if all_jobs else []
        if name == "k":
            f_loss = Finding(f"k_loss:{family}", "5.1.3", figure, "More mixture components lower the held-out loss, "
                             "saturating after k = 8 (k = 1, 2 with 50·10³, 30·10³ parameters, the rest 15·10³)" + tag,
                             jobs=job)
            f_sim = Finding(f"k_sim:{family}", "5.1.3", figure, "k = 1 cannot assemble; only k > 1 succeed; k = 4 "
                            "performs best (12 s, 20 rollouts from the fixed start)" + tag, jobs=job)
            if len(values) >= 2:
                upto8 = [v for v in values if float(v) <= 8]
                rho = spearman([float(v) for v in upto8], [loss[v] for v in upto8])
                drop = loss[values[0]] - loss[upto8[-1]]
                after = [loss[v] for v in values if float(v) > 8]
                saturates = bool(after) and abs(min(after) - loss[upto8[-1]]) < 0.25 * abs(drop)
                f_loss.ours = ", ".join(f"k={v}: {loss[v]:.3f}" for v in values)
                f_loss.verdict = _verdict([rho <= -0.8 and drop > 0, saturates])
                f_loss.evidence = (f"Spearman(k≤8, loss) = {rho:.2f}; loss k={values[0]}→{upto8[-1]} falls by {drop:.3f}; "
                                   f"beyond 8 it changes by {'—' if not after else f'{min(after) - loss[upto8[-1]]:.3f}'}. "
                                   "Rule: falls (ρ ≤ −0.8) and saturates (change beyond 8 < 25 % of the fall).")
                short, _ = _limits(all_jobs)
                rates = {v: _rate(groups[v], short) for v in values}
                best = max((v for v in values if float(v) > 1), key=lambda v: rates[v].value, default=None)
                if "1" in rates and best is not None:
                    parts = {"k = 1 below the best k > 1 (intervals apart)": rates["1"].high < rates[best].low,
                             "k = 4 as good as the best (intervals overlap)": "4" in rates and rates["4"].overlaps(rates[best])}
                    _success_finding(f_sim, rates, parts, f"success within {short} on the reported mixed starts.")
                    if any(j.variants.get("fixed") for j in all_jobs):
                        f_sim.evidence += " Fixed start: " + _rates_text(
                            {v: _rate(groups[v], short, "fixed") for v in values}, "k") + "."
                    pushing = _how_they_push_text(root, family, {v: groups[v] for v in values})
                    if pushing:
                        f_sim.evidence += " " + pushing
                    lse = _decoded(root, family)
                    if lse:
                        f_sim.evidence += (" Decoded by least squares instead of sampled (the decoding finding), "
                                           f"within {short}: " + _rates_text(
                                               {v: _rate(lse[v], short) for v in values if v in lse}, "k") + ".")
            f_loss.figures = f_sim.figures = png
            if len(values) >= 2:
                f_loss.figures = [*png, *_loss_split_evidence(root, family, name, values, f_loss)]
            out += [f_loss, f_sim]
        elif name == "memory":
            f_loss = Finding(f"memory_loss:{family}", "5.1.4", figure,
                             "Longer sequence memory N lowers the held-out loss; N = 500 lowest" + tag,
                             jobs=(*job, f"memory_loss_{family}"))
            f_sim = Finding(f"memory_sim:{family}", "5.1.4", figure, "A minimal memory is needed to succeed; N = 500 "
                            "performs best (12 s, 20 rollouts from the fixed start)" + tag, jobs=job)
            shared = _shared_memory_loss(root, family)
            if len(values) >= 2 and shared:
                scored = [v for v in values if v in shared]
                mean = {v: float(np.mean([d.mean() for d in shared[v]])) for v in scored}
                # against the shortest N on the same demos and seeds: the demos differ far more from each other
                # than the models do on one demo, so only a paired interval can separate them
                gain = {v: bootstrap_rate([a - b for a, b in zip(shared[v], shared[scored[0]])]) for v in scored[1:]}
                rho = spearman([float(v) for v in scored], [mean[v] for v in scored])
                lowest = min(scored, key=lambda v: mean[v])
                own_rho = spearman([float(v) for v in values], [loss[v] for v in values])
                longest = gain.get(values[-1])
                f_loss.ours = ", ".join(f"N={v}: {mean[v]:.3f}" + (f" ({gain[v].value:+.3f} [{gain[v].low:+.3f}, "
                                        f"{gain[v].high:+.3f}] to N={scored[0]})" if v in gain else "") for v in scored)
                f_loss.verdict = _verdict([rho <= -0.7, lowest == values[-1] and longest is not None and longest.high < 0])
                f_loss.evidence = (
                    f"On the steps every N can predict (the longest N's history, {shared[scored[0]][0].size} held-out "
                    f"demos; mean over demos and seeds, the difference to N = {scored[0]} with a 95 % interval over "
                    f"both, paired): Spearman(N, loss) = {rho:.2f}, lowest at N = {lowest}. Each model's own curve, "
                    f"scored where its N allows (other samples for every N), gives best losses "
                    f"{', '.join(f'N={v}: {loss[v]:.3f}' for v in values)} (ρ = {own_rho:.2f}). Rule: on the shared "
                    "steps ρ ≤ −0.7, and the longest N lowest with its interval to the shortest below 0.")
                f_loss.figures = [p for p in (root / "5.1" / f"memory_loss_{family}" / "shared_loss.png",) if p.is_file()]
                f_loss.figures += _loss_split_evidence(root, family, name, values, f_loss)
            carried_png = []
            if len(values) >= 2:
                short, _ = _limits(all_jobs)
                rates = {v: _rate(groups[v], short) for v in values}
                best = max(values, key=lambda v: rates[v].value)
                parts = {f"N = {values[0]} below the best (intervals apart)": rates[values[0]].high < rates[best].low,
                         f"N = {values[-1]} as good as the best": rates[values[-1]].overlaps(rates[best])}
                _success_finding(f_sim, rates, parts, f"success within {short} on the reported mixed starts.")
                carried_png = _carried_memory_evidence(root, family, f_sim)  # context, not part of the verdict
            f_loss.figures, f_sim.figures = [*png, *f_loss.figures], [*png, *carried_png]
            out += [f_loss, f_sim, check_windows(root, family, groups)]
        elif name == "features":
            f_loss = Finding(f"features_loss:{family}", "5.1.5", figure, "With f_h in the input the held-out loss is "
                             "far lower; x, ẋ and x+ẋ are alike" + tag, jobs=job)
            f_sim = Finding(f"features_sim:{family}", "5.1.5", figure, "x alone is a good input, ẋ alone succeeds in "
                            "56 %, x,ẋ,f_h is the most robust (20 s, 30 mixed starts)" + tag, jobs=job)
            full = "x,x_dot,f_h"
            if full in loss and len(values) >= 2:
                others = [loss[v] for v in values if v != full]
                gap, spread = min(others) - loss[full], max(others) - min(others)
                f_loss.ours = ", ".join(f"{v}: {loss[v]:.3f}" for v in values)
                f_loss.verdict = _verdict([gap > 0, gap > spread])
                f_loss.evidence = (f"gap to the best reduced input {gap:.3f}, spread among them {spread:.3f}. "
                                   "Rule: lower, and by more than the reduced inputs differ.")
                _, long = _limits(all_jobs)
                rates = {v: _rate(groups[v], long) for v in values}
                best = max(values, key=lambda v: rates[v].value)
                good = 0.5 * rates[best].value  # "a good input": at least half the best model's rate
                parts = {"x,ẋ,f_h as good as the best": rates[full].overlaps(rates[best]),
                         "x alone good": "x" in rates and rates["x"].high >= good,
                         "ẋ alone good": "x_dot" in rates and rates["x_dot"].high >= good}
                _success_finding(f_sim, rates, parts, f"success within {long} on the reported mixed starts; "
                                 "'good' = interval reaches half the best rate (thesis ẋ alone: 56 %).")
            f_loss.figures = f_sim.figures = png
            if full in loss and len(values) >= 2:
                f_loss.figures = [*png, *_loss_split_evidence(root, family, name, values, f_loss)]
            out += [f_loss, f_sim]
        elif name == "quality":
            f_sim = Finding(f"quality_sim:{family}", "5.1.6", figure, "All demonstrations give the best skill; Q1→Q2 "
                            "(25 % of the data) is about as good; Q3→∞ is degraded (12 s, 30 fixed-start trials)" + tag,
                            jobs=job)
            if "train" in values and len(values) >= 2:
                short, _ = _limits(all_jobs)
                rates = {v: _rate(groups[v], short) for v in values}
                best = max(values, key=lambda v: rates[v].value)
                parts = {"all data as good as the best": rates["train"].overlaps(rates[best]),
                         "Q1→Q2 close to all data": "q1_q2" in rates and rates["q1_q2"].overlaps(rates["train"]),
                         "Q3→∞ the worst": "q3_inf" in rates and rates["q3_inf"].value == min(r.value for r in rates.values())}
                _success_finding(f_sim, rates, parts, f"success within {short} on the reported mixed starts.")
                if all("strength_1" in j.variants for j in all_jobs):  # how fast each quarter's skill is unscaled
                    f_sim.evidence += (f" At strength 1.0, within {short}: " + _rates_text(
                        {v: _rate(groups[v], short, "strength_1") for v in values}, "quality") + ".")
            f_sim.figures = png
            out.append(f_sim)
        elif name == "baselines":
            f_sim = Finding(f"baselines_sim:{family}", "3.3 / 5.1", figure, "A distribution (MDN) is needed, a mean-"
                            "squared-error head cannot represent the strategies; sequence memory (LSTM) is needed" + tag,
                            jobs=job)
            if "lstm_mdn" in values and len(values) >= 2:
                _, long = _limits(all_jobs)
                rates = {v: _rate(groups[v], long) for v in values}
                parts = {"LSTM-MSE below LSTM-MDN": "lstm_mse" in rates and rates["lstm_mse"].high < rates["lstm_mdn"].low,
                         "memoryless MDN below LSTM-MDN": "mlp_mdn" in rates and rates["mlp_mdn"].high < rates["lstm_mdn"].low}
                _success_finding(f_sim, rates, parts, f"success within {long} on the reported mixed starts.")
            f_sim.figures = png
            out.append(f_sim)
        elif name == "wrench_noise":
            out.append(check_wrench_noise(root, family, values, groups, png))
        elif name == "start_padding":
            out.append(check_start_padding(root, family, values, groups, png))
        elif name == "k_units":
            out.append(check_k_units(root, family, groups, png))
    out.append(check_decoding(root, family))
    out.append(check_padding_with_noise(root, family))
    out.append(check_fidelity(root, family))
    return out


def _how_they_push_text(root: Path, family: str, groups: dict[str, list[SweepJob]]) -> str:
    """How much the applied force changes every 0.1 s (RMS), and how much of the time and for how long the skill lets
    go (``let_go_fraction``, ``let_go_mean_s``), medians over seeds, per setting and for the teachers on the same
    starts; each part empty unless every job recorded it."""
    teacher_wrenches = [(_json(p) or {}).get("wrench") or {} for p in
                        sorted((root / "5.1" / f"teachers_{family}").glob("seed_*/results.json"))]

    def median(wrenches: list, key: str) -> float | None:
        values = [w.get(key) for w in wrenches]
        return float(np.median(values)) if values and None not in values else None

    def per_setting(key: str) -> tuple[dict, float | None] | None:
        values = {v: median([j.wrench or {} for j in jobs], key) for v, jobs in groups.items()}
        return None if not values or None in values.values() else (values, median(teacher_wrenches, key))

    out = []
    change = per_setting("change_rms_force_N")
    if change:
        dt = next(j.wrench["dt_s"] for jobs in groups.values() for j in jobs)
        out.append(f"Applied force, RMS change per {dt:g} s: " + ", ".join(f"{v}: {c:.1f} N" for v, c in change[0].items())
                   + ("" if change[1] is None else f"; teachers {change[1]:.1f} N") + ".")
    share, spell = per_setting("let_go_fraction"), per_setting("let_go_mean_s")
    if share and spell:
        out.append("Let go, share of live frames (mean spell): " + ", ".join(
            f"{v}: {100 * share[0][v]:.1f} % ({spell[0][v]:.2f} s)" for v in share[0])
            + ("" if share[1] is None or spell[1] is None else f"; teachers {100 * share[1]:.1f} % ({spell[1]:.2f} s)")
            + ".")
    return " ".join(out)


def _decoded(root: Path, family: str) -> dict[str, list[SweepJob]]:
    """The k sweep's models decoded by least squares (the ``decoding_<family>`` job), by k."""
    d = root / "5.1" / f"decoding_{family}"
    return _by_value(load_sweep(d, "k", trained=False)) if d.is_dir() else {}


def check_decoding(root: Path, family: str) -> Finding:
    """Section 3.3.5: sampling the mixture against its least-squares estimate, every model of the k sweep both
    ways on the same starts (the sweep's own evaluation and the ``decoding_<family>`` job)."""
    f = Finding(f"decoding:{family}", "3.3.5", "section 3.3.5", "A least-squares estimate of the mixture averages "
                "the strategies and loses them; the skill must sample, and the randomness also breaks deadlocks "
                f"({family} operators)", jobs=(f"sweep_k_{family}", f"decoding_{family}"))
    sweep_dir = root / "5.1" / f"sweep_k_{family}"
    sampled = _by_value(load_sweep(sweep_dir, "skill.k")) if sweep_dir.is_dir() else {}
    lse = _decoded(root, family)
    values = _order([v for v in sampled if v in lse], "skill.k")
    if not values:
        return f
    _, long = _limits([j for v in values for j in sampled[v]])
    rates = {"sampled": {v: _rate(sampled[v], long) for v in values},
             "least squares": {v: _rate(lse[v], long) for v in values}}
    parts = {f"sampling above least squares at k = {v} (intervals apart)":
             rates["least squares"][v].high < rates["sampled"][v].low for v in values}
    _success_finding(f, {**{f"{v} sampled": rates["sampled"][v] for v in values},
                         **{f"{v} least squares": rates["least squares"][v] for v in values}},
                     parts, f"success within {long} on the reported mixed starts, the same starts both ways.")
    f.ours = "; ".join(f"k={v}: sampled {rates['sampled'][v]}, least squares {rates['least squares'][v]}"
                       for v in values)
    f.figures = [plot_sweep_summary(f"section 3.3.5: sampled vs least-squares decoding ({family} operators)", "k",
                                    values, {}, {f"{name}, {long}": r for name, r in rates.items()},
                                    root / "5.1" / f"decoding_{family}" / "summary.png")]
    return f


def check_windows(root: Path, family: str, carried: dict[str, list[SweepJob]]) -> Finding:
    """Fig. 5.5's success once more with every model of the memory sweep run on its training windows (the
    ``windows_<family>`` job) instead of with its state carried from the start (the sweep's own evaluation,
    ``carried``), on the same starts."""
    f = Finding(f"memory_window:{family}", "5.1.4", "Fig. 5.5", "A minimal memory is needed to succeed — also when "
                "each prediction sees exactly the window the skill was trained on instead of its state carried from "
                f"the start of execution (ours; {family} operators)", jobs=(f"sweep_memory_{family}", f"windows_{family}"))
    d = root / "5.1" / f"windows_{family}"
    windowed = _by_value(load_sweep(d, "memory", trained=False)) if d.is_dir() else {}
    values = _order([v for v in carried if v in windowed], "train.memory")
    if len(values) < 2:
        return f
    short, _ = _limits([j for v in values for j in carried[v]])
    rates = {"state carried": {v: _rate(carried[v], short) for v in values},
             "training window": {v: _rate(windowed[v], short) for v in values}}
    window = rates["training window"]
    best = max(values, key=lambda v: window[v].value)
    parts = {f"N = {values[0]} on its window below the best on theirs (intervals apart)":
             window[values[0]].high < window[best].low}
    _success_finding(f, window, parts, f"success within {short} on the reported mixed starts, the same starts both "
                     "ways.")
    f.ours = "; ".join(f"N={v}: carried {rates['state carried'][v]}, window {window[v]}" for v in values)
    f.figures = [plot_sweep_summary(f"Fig. 5.5: state carried vs training windows ({family} operators)", "memory",
                                    values, {}, {f"{name}, {short}": r for name, r in rates.items()},
                                    d / "summary.png")]
    return f


def _reaches(rate: Rate, target: Rate) -> bool:
    """``rate`` is as good as ``target``: the intervals overlap, or it lies above."""
    return rate.overlaps(target) or rate.value >= target.value


def teachers_rates(root: Path, family: str) -> dict[str, Rate] | None:
    """The demonstrators' success per time limit on the sweeps' starts (the ``teachers_<family>`` job).

    One folder per training seed's starts (``seed_<s>``); the interval is bootstrapped over them as over seeds.
    """
    runs = [_successes(_read_csv(csv_path)) for csv_path in sorted((root / "5.1" / f"teachers_{family}").glob(
        "seed_*/rollouts.csv"))]
    if not runs:
        return None
    return {lim: bootstrap_rate([run[lim] for run in runs]) for lim in runs[0]}


def check_modes(root: Path, family: str) -> Finding:
    """Section 3.2.4: the demonstrations are ambiguous — from one situation people push in separated ways.

    Read from the ``analyze_<family>`` job (:func:`warp_assembly.demos.modes.force_modes`).
    """
    f = Finding(f"modes:{family}", "3.2.4", "Fig. 3.9", "The demonstrations are ambiguous: from the same situation "
                "people apply different wrenches, which a skill must represent as a distribution (k > 1, Fig. 5.4) "
                f"({family} operators)", jobs=(f"analyze_{family}",))
    d = root / "data" / f"analysis_{family}"
    results = _json(d / "results.json")
    modes = (results or {}).get("force_modes")
    if not modes:
        return f
    n = int(modes["queries"])
    found = bootstrap_rate([np.arange(n) < round(modes["bimodal_fraction"] * n)])
    null = bootstrap_rate([np.arange(n) < round(modes["null_fraction"] * n)])
    per_bin = ", ".join(
        f"{a:g}–{b:g} mm: {100 * v:.0f} %" if b < 1e6 else f"> {a:g} mm: {100 * v:.0f} %"
        for a, b, v in zip(modes["by_distance"]["edges_mm"][:-1], modes["by_distance"]["edges_mm"][1:],
                           modes["by_distance"]["bimodal_fraction"]))
    f.ours = (f"{found} of {n} situations hold two separated f_h modes among their {modes['neighbours']} nearest other "
              f"demonstrations (Gaussian surrogate: {null}); median separation D = {modes['median_separation']:.1f}; "
              f"by distance to the goal {per_bin}; most often along " + ", ".join(
                  f"{axis} ({100 * v:.0f} %)" for axis, v in sorted((modes.get("by_axis") or {}).items(),
                                                                    key=lambda kv: -kv[1])[:3]))
    f.verdict = _verdict([found.low > null.high])
    f.evidence = ("Rule: the share of bimodal situations lies above the test's false-positive rate (intervals apart). "
                  "A lower bound: the per-axis test finds modes ≥ 6 σ apart always, 5 σ in 75 %, 4 σ in 25 % of "
                  "neighbourhoods (tests/test_demo_modes.py's set-up).")
    f.figures = [d / "force_modes.png"]
    return f


#: the thesis' demonstrations (Fig. 5.1): median duration [s]; the band a dataset's median must fall in to match it
THESIS_MEDIAN_DEMO_S, MEDIAN_BAND = 18.0, (12.0, 27.0)
#: the thesis' plateaus of Fig. 5.3 ("slightly over 10 mm", "around 5 mm") as distance bands [mm]
THESIS_PLATEAUS_MM = ((10.0, 13.0), (4.0, 6.0))


def check_dataset(root: Path, family: str, training_drained: bool = False) -> list[Finding]:
    """Fig. 5.1 (the dataset, its durations and quality quartiles) from the ``analyze_<family>`` job's summary of
    the training demonstrations, and Fig. 5.2 (the operators' learning effect) from a drained session with each
    person's experience in session order: the training session itself when ``training_drained``
    (:func:`reproduction.plan.training_session_drained`), else the same session recorded so
    (``analyze_drained_<family>``). A session stopped at its target cuts off the slow trials still running, so its
    late trials look quick whether or not anyone learnt (:class:`warp_assembly.demos.recorder.RecordConfig`)."""
    session_job = f"analyze_{family}" if training_drained else f"analyze_drained_{family}"
    f1 = Finding(f"dataset:{family}", "5.1.1", "Fig. 5.1", "1155 training and 101 evaluation demonstrations, ≈ 7 h "
                 f"10 min of assembly, median ≈ {THESIS_MEDIAN_DEMO_S:g} s, split into quality quarters at the duration "
                 f"quartiles Q1-Q3 ({family} operators)", jobs=(f"analyze_{family}",))
    f2 = Finding(f"learning:{family}", "5.1.1", "Fig. 5.2", "Growing experience with the teach device decreases the "
                 f"average duration of assembly over the order of recording ({family} operators)", jobs=(session_job,))
    r = _json(root / "data" / f"analysis_{family}" / "results.json")
    drained_dir = root / "data" / (f"analysis_{family}" if training_drained else f"analysis_drained_{family}")
    drained = _json(drained_dir / "results.json")
    if r:
        med, (q1, q2, q3) = r["duration_s"]["median"], r["duration_quartiles_s"]
        masks = r.get("masks") or {}
        quarters = "/".join(str(masks.get(m, "—")) for m in ("q0_q1", "q1_q2", "q2_q3", "q3_inf"))
        f1.ours = (f"{r['demos']} training demonstrations ({masks.get('valid', '—')} more held out), "
                   f"{r['total_duration_s'] / 3600:.1f} h of assembly, median {med:.1f} s, Q1-Q3 {q1:.1f} / "
                   f"{q2:.1f} / {q3:.1f} s; quarters of {quarters} demos")
        if drained and not training_drained:
            f1.ours += f" (the session drained: median {drained['duration_s']['median']:.1f} s)"
        f1.verdict = _verdict([MEDIAN_BAND[0] <= med <= MEDIAN_BAND[1]])
        f1.evidence = (f"Rule: the training demonstrations' median duration within {MEDIAN_BAND[0]:g}-"
                       f"{MEDIAN_BAND[1]:g} s (the thesis' {THESIS_MEDIAN_DEMO_S:g} s, −⅓ … +½). The demonstrators "
                       "are simulated people (docs/demonstrators.md); the hasty family is ours and faster by design."
                       + ("" if training_drained else " The session stopped at its target, cutting off the slow "
                          "trials still running: its durations are biased short against the drained session's."))
        f1.figures = [p for p in (root / "data" / f"analysis_{family}" / "durations.png",) if p.is_file()]
    trend = (drained or {}).get("duration_trend") or {}
    if trend.get("spearman_rho_ci"):
        lo, hi = trend["spearman_rho_ci"]
        session = "training" if training_drained else "drained"
        f2.ours = (f"Spearman ρ(order of recording, duration) = {trend['spearman_rho']:.2f} [{lo:.2f}, {hi:.2f}] over "
                   f"{drained['demos']} demonstrations of the {session} session; first quarter "
                   f"{trend['first_quarter_mean_s']:.1f} s → last quarter {trend['last_quarter_mean_s']:.1f} s")
        f2.verdict = _verdict([hi < 0])
        cut = {} if training_drained else ((r or {}).get("duration_trend") or {})
        f2.evidence = ("Rule: ρ's 95 % bootstrap interval (over demonstrations) lies below 0, on a session drained "
                       "(every trial it started ran to its end). The simulated people learn by construction "
                       "(docs/demonstrators.md); the check is whether it shows through the varying starts."
                       + (f" The training dataset, cut off at its target, gives ρ = {cut['spearman_rho']:.2f} "
                          f"[{cut['spearman_rho_ci'][0]:.2f}, {cut['spearman_rho_ci'][1]:.2f}]: its late trials are "
                          "the quick ones that finished in time." if cut.get("spearman_rho_ci") else ""))
        f2.figures = [p for p in (drained_dir / "durations_by_order.png",) if p.is_file()]
    return [f1, f2]


def check_execution(root: Path, family: str) -> Finding:
    """Fig. 5.3: the thesis' skill (k = 4) from the thesis' fixed start, and where its goal distance plateaus
    (the ``execution_<family>`` job's curves, :mod:`skill_model.plateaus`)."""
    far_band, near_band = THESIS_PLATEAUS_MM
    f = Finding(f"execution:{family}", "5.1.2", "Fig. 5.3", "The skill assembles from the fixed start; its goal "
                f"distance plateaus slightly over 10 mm and around 5 mm, where the part jams ({family} operators)",
                jobs=(f"sweep_k_{family}", f"execution_{family}"))
    d = root / "5.1" / f"execution_{family}"
    runs = load_sweep(d, "seed", trained=False) if d.is_dir() else []
    curves = sorted(d.rglob("distance_curve.csv")) if d.is_dir() else []
    if not runs or not curves:
        return f
    read = [read_distance_curves(c) for c in curves]
    dt = read[0][1]
    T = min(c.shape[0] for c, _ in read)
    pooled = np.concatenate([c[:T] for c, _ in read], axis=1)
    profile = stall_profile(pooled, dt)
    passage = ", ".join(f"{mm} {_seconds(p['median_s'])}" for mm, p in first_passage(pooled, dt).items())
    short, _ = _limits(runs)
    rate = _rate(runs, short)
    top = profile.peaks()[:3]
    in_band = lambda band: any(band[0] <= p <= band[1] for p in top)  # noqa: E731
    f.ours = (f"from the fixed start {rate} within {short} ({profile.rollouts} rollouts, {len(runs)} seeds); most "
              f"stalled at {', '.join(f'{p:g}' for p in top) or '—'} mm (stalled {profile.stalled_s.sum():.1f} s per "
              f"rollout in all); median first passage {passage}")
    parts = {"assembles from the fixed start": rate.value > 0,
             f"a plateau at {far_band[0]:g}-{far_band[1]:g} mm": in_band(far_band),
             f"a plateau at {near_band[0]:g}-{near_band[1]:g} mm": in_band(near_band)}
    f.verdict = _verdict(list(parts.values()))
    f.evidence = ("; ".join(f"{k}: {'yes' if v else 'no'}" for k, v in parts.items()) + ". Rule: success within "
                  f"{short} above 0, and the three most stalled 1-mm bands (local maxima of the time the distance "
                  "moves < 0.2 mm in 0.5 s) include one in each of the thesis' plateau bands.")
    f.figures = [plot_stall_profile({"k = 4, fixed start": profile}, [0.5 * (a + b) for a, b in THESIS_PLATEAUS_MM],
                                    f"Fig. 5.3: where the skill stalls ({family} operators)", d / "stalls.png"),
                 *[p for p in (d / "seed_0" / "distance.png",) if p.is_file()]]
    return f


def _seconds(value: float | None) -> str:
    return "—" if value is None else f"{value:.1f} s"


def check_fidelity(root: Path, family: str) -> Finding:
    """The default skill (k = 4 of the k sweep) at strength 1.0 against its own teachers on the same starts."""
    f = Finding(f"fidelity:{family}", "5.1", "—", "(a check of ours) the skill at strength 1.0 is as fast as its "
                f"teachers: success within the longest limit, skill vs the demonstrators on the same starts ({family})",
                jobs=(f"sweep_k_{family}", f"teachers_{family}"))
    jobs = [j for j in load_sweep(root / "5.1" / f"sweep_k_{family}", "skill.k") if j.value == "4"] \
        if (root / "5.1" / f"sweep_k_{family}").is_dir() else []
    teachers = teachers_rates(root, family)
    if not jobs or teachers is None or not any("strength_1" in j.variants for j in jobs):
        return f
    _, long = _limits(jobs)
    s1, scaled = _rate(jobs, long, "strength_1"), _rate(jobs, long)
    f.ours = f"strength 1.0: {s1}; default strength: {scaled}; teachers: {teachers[long]}"
    f.verdict = "inconclusive" if s1.value == 0 and teachers[long].value == 0 else (
        "holds" if _reaches(s1, teachers[long]) else "does not")
    f.evidence = f"Rule: the strength-1.0 interval overlaps the teachers' (or lies above it), within {long}."
    return f


def check_wrench_noise(root: Path, family: str, values: list[str], groups: dict[str, list[SweepJob]], png: list[Path]) -> Finding:
    """Beyond the thesis: training noise on the fed-back wrench, judged at strength 1.0 against the teachers."""
    f = Finding(f"wrench_noise:{family}", "5.1", "ours (fidelity)", "(ours, beyond the thesis) noise on the fed-back "
                "wrench input in training makes the skill at strength 1.0 as fast as its teachers, where the "
                f"thesis' recipe (noise 0) is slower ({family} operators)", figures=png,
                jobs=(f"sweep_wrench_noise_{family}", f"teachers_{family}"))
    return _against_baseline_and_teachers(f, root, family, values, groups, "0.0", "noise")


def check_start_padding(root: Path, family: str, values: list[str], groups: dict[str, list[SweepJob]], png: list[Path]) -> Finding:
    """Beyond the thesis: the demos' starts padded with rest rows (with wrench noise 2.0), against the teachers."""
    f = Finding(f"start_padding:{family}", "5.1", "ours (fidelity)", "(ours, beyond the thesis) padding the demos' "
                "starts with rest rows (`skill.start_padding` 25), with noise 2.0 on the fed-back wrench, makes the "
                "skill at strength 1.0 as fast as its teachers, where the noise alone (padding 0) is slower "
                f"({family} operators)", figures=png, jobs=(f"sweep_start_padding_{family}", f"teachers_{family}"))
    return _against_baseline_and_teachers(f, root, family, values, groups, "0", "padding")


def check_k_units(root: Path, family: str, units: dict[str, list[SweepJob]], png: list[Path]) -> Finding:
    """Beyond the thesis: is Fig. 5.4's fixed parameter budget, which leaves a larger head fewer LSTM units, what
    makes the larger k worse? The k_units sweep (every k at k = 4's units) against the k sweep (each k at its
    budget's), on the same starts, within the shorter limit."""
    f = Finding(f"k_units:{family}", "5.1.3", "Fig. 5.4", "(ours) a larger k assembles worse than k = 4 only because "
                "the fixed parameter budget leaves it fewer LSTM units: given k = 4's units it is as good as k = 4 and "
                f"better than at its budget ({family} operators)", figures=png,
                jobs=(f"sweep_k_{family}", f"sweep_k_units_{family}"))
    budgeted = _by_value(load_sweep(root / "5.1" / f"sweep_k_{family}", "skill.k")) \
        if (root / "5.1" / f"sweep_k_{family}").is_dir() else {}
    larger = [k for k in _order(list(units), "skill.k") if float(k) > 4 and k in budgeted]
    if "4" not in budgeted or not larger:
        return f
    short, _ = _limits([j for jobs in (*units.values(), *budgeted.values()) for j in jobs])
    at_budget = {k: _rate(budgeted[k], short) for k in ("4", *larger)}
    held = {k: _rate(units[k], short) for k in larger}

    def n_units(jobs: list[SweepJob]) -> str:
        return "/".join(sorted({str(j.units) for j in jobs}))

    parts = {}
    for k in larger:
        parts[f"k = {k} at k = 4's units above k = {k} at its budget (intervals apart)"] = \
            at_budget[k].high < held[k].low
        parts[f"k = {k} at k = 4's units as good as k = 4"] = _reaches(held[k], at_budget["4"])
    _success_finding(f, held, parts, f"success within {short} on the reported mixed starts, the same starts for "
                     "both sweeps.")
    f.ours = f"within {short}: " + "; ".join(
        f"k={k}: {n_units(units[k])} units {held[k]}, at its budget ({n_units(budgeted[k])} units) {at_budget[k]}"
        for k in larger) + f"; k=4 ({n_units(budgeted['4'])} units): {at_budget['4']}"
    return f


def check_padding_with_noise(root: Path, family: str) -> Finding:
    """Beyond the thesis: the 2 x 2 of start padding {0, 25} and wrench noise {0, 2} at strength 1.0 — does the
    recipe need both, or does one lever do the work alone? Cells from the wrench_noise (padding 0), start_padding
    (noise 2) and padding_alone (noise 0) sweeps."""
    f = Finding(f"padding_with_noise:{family}", "5.1", "ours (fidelity)", "(ours, beyond the thesis) the padded "
                "starts and the noise on the fed-back wrench need each other: with both the skill at strength 1.0 is "
                f"faster than with either alone ({family} operators)",
                jobs=tuple(f"sweep_{s}_{family}" for s in ("wrench_noise", "padding_alone", "start_padding")))
    cells = {}
    for sweep, key, value, cell in (("wrench_noise", "train.wrench_input_noise", "0.0", "neither"),
                                    ("wrench_noise", "train.wrench_input_noise", "2.0", "noise alone"),
                                    ("padding_alone", "skill.start_padding", "25", "padding alone"),
                                    ("start_padding", "skill.start_padding", "25", "both")):
        jobs = [j for j in load_sweep(root / "5.1" / f"sweep_{sweep}_{family}", key) if j.value == value] \
            if (root / "5.1" / f"sweep_{sweep}_{family}").is_dir() else []
        if jobs and any("strength_1" in j.variants for j in jobs):
            cells[cell] = jobs
    if len(cells) < 4:
        return f
    short, _ = _limits([j for jobs in cells.values() for j in jobs])
    rates = {cell: _rate(jobs, short, "strength_1") for cell, jobs in cells.items()}
    parts = {f"both above {alone} (intervals apart)": rates[alone].high < rates["both"].low
             for alone in ("noise alone", "padding alone")}
    _success_finding(f, rates, parts, f"success within {short} at strength 1.0 on the reported mixed starts.")
    f.ours = "strength 1.0: " + "; ".join(f"{cell}: {r}" for cell, r in rates.items())
    f.figures = [plot_sweep_summary(f"padding x wrench noise ({family} operators)", "levers", list(cells),
                                    {c: [j.curve for j in jobs] for c, jobs in cells.items()},
                                    {f"strength 1.0, {short}": rates},
                                    root / "5.1" / f"sweep_padding_alone_{family}" / "two_by_two.png")]
    return f


def _against_baseline_and_teachers(f: Finding, root: Path, family: str, values: list[str],
                                   groups: dict[str, list[SweepJob]], baseline: str, label: str) -> Finding:
    """Fill ``f``: the best non-baseline setting at strength 1.0 is above ``baseline`` (intervals apart) and
    reaches the teachers, within the shorter time limit."""
    teachers = teachers_rates(root, family)
    all_jobs = [j for v in values for j in groups[v]]
    if baseline not in values or len(values) < 2 or teachers is None or not any("strength_1" in j.variants for j in all_jobs):
        return f
    short, _ = _limits(all_jobs)
    rates = {v: _rate(groups[v], short, "strength_1") for v in values}
    best = max((v for v in values if v != baseline), key=lambda v: rates[v].value)
    parts = {f"{label} {best} above {label} {baseline} (intervals apart)": rates[baseline].high < rates[best].low,
             f"{label} {best} reaches the teachers' {teachers[short]}": _reaches(rates[best], teachers[short])}
    _success_finding(f, rates, parts, f"success within {short} at strength 1.0 on the reported mixed starts.")
    f.ours = "strength 1.0: " + _rates_text(rates, label) + f"; teachers: {teachers[short]}"
    return f


def _json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _per_robot(f: Finding, results: dict | None, check, rule: str) -> None:
    """Fill ``f`` from a study's ``results["robots"]``: ``check(robot, r) -> (text, [parts])`` per robot."""
    if not results:
        return
    texts, parts = [], []
    for robot, r in results["robots"].items():
        text, ok = check(robot, r)
        texts.append(text)
        parts += ok
    f.ours, f.verdict, f.evidence = "; ".join(texts), _verdict(parts), "Rule per robot: " + rule



def _heatmaps(robot: str, r: dict) -> tuple[str, list[bool]]:
    m = r["mappings"]
    fd = sorted((float(k.split("=")[1]), v["mean_offdiag_std"]) for k, v in m.items() if k.startswith("FD γ="))
    return (f"{robot}: off-diagonal std JI {m['JI']['mean_offdiag_std']:.2g}, JT {m['JT']['mean_offdiag_std']:.2g}, "
            f"FD γ={fd[0][0]:g}…{fd[-1][0]:g}: {fd[0][1]:.2g}…{fd[-1][1]:.2g}",
            [m["JI"]["mean_offdiag_std"] < 1e-9, spearman([g for g, _ in fd], [x for _, x in fd]) < -0.8,
             fd[-1][1] < m["JT"]["mean_offdiag_std"]])


def _singular_path(robot: str, r: dict) -> tuple[str, list[bool]]:
    smax, smin = r["max_sigma_max_on_path"], r["median_sigma_min_on_path"]
    fd = [k for _, k in sorted((float(k.split("=")[1]), k) for k in smax if k.startswith("FD γ="))]
    fd_max = max(smax[k] for k in fd)
    return (f"{robot}: max σ_max JI {smax['JI']:.3g}, FD ≤ {fd_max:.3g}; median σ_min JT {smin['JT']:.3g}, "
            f"{fd[0]}…{fd[-1]}: {smin[fd[0]]:.3g}…{smin[fd[-1]]:.3g}, JI {smin['JI']:.3g}",
            [smax["JI"] > 10 * fd_max, smin[fd[-1]] > smin[fd[0]], smin["JT"] < smin["JI"]])


def _conditioning(robot: str, r: dict) -> tuple[str, list[bool]]:
    gamma = r["fd_first_gamma_below_target"]
    return (f"{robot}: median κ below {r['target_kappa']:g} from γ = {gamma}, α = {r['dls_first_alpha_below_target']}",
            [gamma is not None and float(gamma) <= 100])


def _near_singular(robot: str, r: dict) -> tuple[str, list[bool]]:
    fd = sorted((float(g), v) for g, v in r["fd"].items())
    dls = sorted((float(a), v) for a, v in r["dls"].items())
    fd_inst = max(v["rel_instability_median"] for _, v in fd)
    return (f"{robot}: FD rel. manipulability {fd[0][1]['rel_manipulability_median']:.2g}→"
            f"{fd[-1][1]['rel_manipulability_median']:.2g} (γ {fd[0][0]:g}→{fd[-1][0]:g}), max rel. instability "
            f"{fd_inst:.3g}; DLS at α = {dls[0][0]:g}: {dls[0][1]['rel_instability_median']:.3g}",
            [fd[-1][1]["rel_manipulability_median"] > fd[0][1]["rel_manipulability_median"],
             dls[0][1]["rel_instability_median"] > 10 * fd_inst])


def _timing(robot: str, r: dict) -> tuple[str, list[bool]]:
    t = r["median_us_per_config_batched"]
    fd = min(v for k, v in t.items() if k.startswith("FD"))
    return (f"{robot}: batched µs/config " + ", ".join(f"{k} {v:.3g}" for k, v in t.items()),
            [fd < max(v for k, v in t.items() if not k.startswith("FD"))])


#: the section-5.2 studies: study, section, the thesis' statement, the per-robot check, its rule
STUDY_FINDINGS = [
    ("heatmaps", "5.2.2", "JI decouples exactly; JT's mapping depends strongly on the "
     "configuration; FD approaches JI as γ grows",
     _heatmaps, "JI's std ≈ 0, FD's std falls with γ (ρ < −0.8) and ends below JT's."),
    ("singular_path", "5.2.3", "Between two singular configurations JI's σ_max "
     "explodes, JT's σ_min degrades; FD keeps σ_max bounded while σ_min approaches JI's with γ",
     _singular_path, "JI's σ_max > 10× FD's largest; FD's σ_min rises with γ; JT's σ_min below JI's."),
    ("conditioning", "5.2.4", "FD escapes ill-conditioning fast in γ (≈ 75); "
     "DLS needs a low damping α to get there",
     _conditioning, "FD reaches the target median κ by γ ≤ 100."),
    ("near_singular", "5.2.5", "Near singularities FD's manipulability rises with "
     "γ towards JI's while its instability stays bounded; DLS's instability explodes as it nears JI",
     _near_singular, "FD's manipulability rises with γ; DLS's instability at its smallest α > 10× FD's largest."),
    ("timing", "5.2.6", "The FD mapping ranks in the middle of the usual methods and "
     "takes a few µs (one robot, i7-4900MQ)",
     _timing, "the fastest FD variant is faster than the slowest other method (not last)."),
]



def _fig5_15(r: dict) -> tuple[str, list[bool]]:
    fd, jt = r["fd"]["max_path_deviation_m"], r["jt"]["max_path_deviation_m"]
    return f"max deviation FD {1e3 * fd:.2f} mm, JT {1e3 * jt:.2f} mm", [fd < 0.5 * jt]


def _fig5_16(r: dict) -> tuple[str, list[bool]]:
    gains = sorted((float(k.split("=")[1]), v["rms_translation_m"]) for k, v in r.items() if k.startswith("k_p="))
    return (", ".join(f"K_P={g:g}: {1e3 * e:.3g} mm" for g, e in gains),
            [all(b < a for (_, a), (_, b) in zip(gains, gains[1:]))])


def _fig5_17(r: dict) -> tuple[str, list[bool]]:
    ch = {m: r[m]["peak_velocity_change_per_cycle_rad_s"] for m in ("fd", "dls", "ji")}
    return (", ".join(f"{m.upper()} {v:.3g} rad/s per cycle" for m, v in ch.items()),
            [ch["ji"] > 3 * ch["fd"], ch["fd"] < 3 * ch["dls"]])


def _fig5_18(r: dict) -> tuple[str, list[bool]] | str:
    if "sliding_fz_mean_N" not in r:
        return "the smoke size stops before contact"
    return (f"f_z {r['sliding_fz_mean_N']:.2f} ± {r['sliding_fz_std_N']:.2f} N while sliding, |f_x|/f_z "
            f"{r['friction_ratio_fx_over_fz']:.3f}, slid {r['slide_distance_m']:.2f} m",
            [abs(r["sliding_fz_mean_N"] - 20.0) < 1.0, r["slide_distance_m"] > 0.05])


def _fig5_19(r: dict) -> tuple[str, list[bool]] | str:
    if not r["pushes"]:
        return "the smoke size runs no push"
    pushes = r["pushes"]
    errs = [abs(abs(p["displacement_m"]) - abs(p["expected_F_over_K_m"])) / abs(p["expected_F_over_K_m"]) for p in pushes]
    return (", ".join(f"{p['axis']}: {1e3 * p['displacement_m']:.2f} mm (F/K {1e3 * p['expected_F_over_K_m']:.2f})"
                      for p in pushes) + f"; largest error {100 * max(errs):.2f} %", [e < 0.02 for e in errs])


def _stability_map(r: dict) -> tuple[str, list[bool]]:
    ratios = {k: v["median_ratio_to_theory"] for k, v in r.items() if isinstance(v, dict) and "median_ratio_to_theory" in v}
    return (", ".join(f"{k}: {v:.2f}" for k, v in ratios.items()) + " (simulated / theory, median over stiffness)",
            [v is not None and 0.5 <= v <= 1.05 for v in ratios.values()])


#: the section-5.2 control experiments: experiment, section, the thesis' statement, the check, its rule
EXPERIMENT_FINDINGS = [
    ("fig5_15_waypoints", "5.2.7", "FD follows straight lines between waypoints; JT deviates from them",
     _fig5_15, "FD's largest deviation below half of JT's."),
    ("fig5_16_tracking", "5.2.7", "The tracking error of a moving target falls as K_P grows",
     _fig5_16, "RMS translation error strictly falling with K_P."),
    ("fig5_17_singularity", "5.2.7", "Pulled into a singularity FD's joint commands stay smooth like DLS's, JI's spike",
     _fig5_17, "JI's largest per-cycle velocity change > 3× FD's, FD's < 3× DLS's."),
    ("fig5_18_sliding", "5.2.8", "Force control holds 20 N while sliding along a surface, friction as expected",
     _fig5_18, "mean sliding f_z within 20 ± 1 N, over a slide of > 5 cm."),
    ("fig5_19_compliance", "5.2.9", "Compliance control yields the displacement F / K of a virtual spring to a "
     "person's push", _fig5_19, "every push within 2 % of F/K."),
    ("stability_map", "5.2.8", "(ours) the largest stable force gain follows the linear theory "
     "K_P,max = 1/(k dt² Λ⁻¹_zz) at every rate", _stability_map, "the median ratio within [0.5, 1.05] at each rate."),
]


def check_fdcc(root: Path) -> list[Finding]:
    """Section 5.2: the mapping studies (Fig. 5.9-5.14) and the control experiments (Fig. 5.15-5.19)."""
    out = []
    res = {n: _json(root / "5.2" / n / "results.json") for n in [*STUDIES, *EXPERIMENTS]}
    pngs = {n: sorted((root / "5.2" / n).glob("*.png")) for n in [*STUDIES, *EXPERIMENTS]}

    for name, section, thesis, check, rule in STUDY_FINDINGS:
        f = Finding(name, section, STUDIES[name], thesis, figures=pngs[name], jobs=(name,))
        _per_robot(f, res[name], check, rule)
        out.append(f)

    for name, section, thesis, check, rule in EXPERIMENT_FINDINGS:
        f = Finding(name, section, EXPERIMENTS[name], thesis, figures=pngs[name], jobs=(name,))
        if res[name]:
            got = check(res[name])
            if isinstance(got, str):
                f.verdict, f.evidence = "inconclusive", got
            else:
                f.ours, parts = got
                f.verdict, f.evidence = (_verdict(parts) if parts else "not run"), "Rule: " + rule
        out.append(f)
    return out


def check_controllers(root: Path) -> list[Finding]:
    """Section 5.3: the skill controllers on simulated arms."""
    out = []
    for name, (task, figure) in CONTROLLERS.items():
        job = root / "5.3" / name
        r = _json(job / "results.json")
        if name == "satellite":
            f = Finding("controller_satellite", "5.3.1", figure, "The satellite skill on the robot: 75 % of 100 trials "
                        "with goal errors up to 5 cm and 10°", jobs=(f"controller_{name}",))
        else:
            f = Finding("controller_toy_brick", "5.3.2", figure, "The toy skill assembles on the robot, slowed down in "
                        "time and intensity for contact stability (qualitative)", jobs=(f"controller_{name}",))
        if r:
            rows = _read_csv(job / "trials.csv")
            success = np.array([math.isfinite(float(x["time_to_success_s"])) for x in rows])
            rate = bootstrap_rate([success])
            free = r.get("free_part_success_rate")
            f.ours = (f"{rate} of {r['trials']} trials on the {r['robot']} within {r['time_limit_s']:g} s "
                      f"(free part on the same starts: {'—' if free is None else f'{100 * free:.1f} %'})")
            if name == "satellite":
                f.verdict = "inconclusive" if rate.value == 0 else ("holds" if rate.high >= 0.75 else "does not")
                f.evidence = "Rule: the interval reaches 75 %."
            else:
                f.verdict = "inconclusive" if rate.value == 0 else "holds"
                f.evidence = "Rule: assembles at all (the thesis gives no rate)."
            f.figures = [p for p in (job / "traces.png", job / "distance.png") if p.is_file()]
        out.append(f)
    return out


def withhold_unfinished(f: Finding, unfinished: Collection[str]) -> Finding:
    """``f`` itself, or a "not run" copy without numbers or figures when a job it reads is in ``unfinished``."""
    waiting = [j for j in f.jobs if j in unfinished]
    if not waiting:
        return f
    return Finding(f.key, f.section, f.figure, f.thesis, evidence=f"{', '.join(waiting)} not finished: no verdict "
                   "from part of a sweep (fewer seeds or settings than the size's).", jobs=f.jobs)


def all_findings(root: Path, families: Sequence[str], unfinished: Collection[str] = (),
                 training_drained: bool = False, sweeps: Mapping[str, Collection[str]] | None = None) -> list[Finding]:
    """Every finding of chapter 5 for a reproduction folder, in thesis order.

    ``sweeps``: per family, the section-5.1 sweeps the size runs (:func:`reproduction.plan.sweep_names`); None:
    every sweep, on every family.

    ``training_drained``: the training sessions were drained with experience in session order
    (:func:`reproduction.plan.training_session_drained`), so Fig. 5.2 reads them (:func:`check_dataset`).

    ``unfinished``: names of the plan's jobs not done (:attr:`reproduction.plan.Job.done` false); the findings
    that read any of them are reported "not run" (:func:`withhold_unfinished`).
    """
    out = []
    for family in families:
        out += [*check_dataset(root, family, training_drained), check_modes(root, family), check_execution(root, family),
                *check_sweeps(root, family, None if sweeps is None else sweeps.get(family, ()))]
    return [withhold_unfinished(f, unfinished) for f in out + check_fdcc(root) + check_controllers(root)]
