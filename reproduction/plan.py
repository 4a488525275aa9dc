"""The jobs that regenerate chapter 5 at one size, each a script run into its own folder.

A size (``configs/reproduce.yaml``: ``sizes.smoke | reduced | full``) says how many demonstrations,
training iterations, seeds, starts and trials; :func:`make_plan` turns it into :class:`Job` s whose
command lines are the documented ones with the size's overrides. Every job writes only into
``out/<section>/<name>``, and a job whose marker file is there is done (a relaunch skips it).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from assembly_common.results import is_evaluated

ROOT = Path(__file__).resolve().parents[1]

#: section-5.1 sweeps: config name, swept key, thesis figure
SWEEPS = {
    "k": ("skill.k", "Fig. 5.4"),
    "k_units": ("skill.k", "Fig. 5.4"),  # ours: every k at k = 4's LSTM units (configs/sweep/k_units.yaml)
    "memory": ("train.memory", "Fig. 5.5"),
    "features": ("skill.features", "Fig. 5.6"),
    "quality": ("train_mask", "Fig. 5.7"),
    "baselines": ("skill", "section 3.3"),
    "wrench_noise": ("train.wrench_input_noise", "ours (fidelity)"),
    "start_padding": ("skill.start_padding", "ours (fidelity)"),
    "padding_alone": ("skill.start_padding", "ours (fidelity)"),
}
#: section-5.2 studies: script stem and thesis figure
STUDIES = {
    "heatmaps": "Fig. 5.8-5.9", "singular_path": "Fig. 5.10", "conditioning": "Fig. 5.11",
    "near_singular": "Fig. 5.12-5.13", "timing": "Fig. 5.14",
}
#: section-5.2 experiments: script stem and thesis figure
EXPERIMENTS = {
    "fig5_15_waypoints": "Fig. 5.15", "fig5_16_tracking": "Fig. 5.16", "fig5_17_singularity": "Fig. 5.17",
    "fig5_18_sliding": "Fig. 5.18", "fig5_19_compliance": "Fig. 5.19", "stability_map": "stability map",
}
#: section-5.3 skill controllers: job name, eval_skill_controller task, thesis figure
CONTROLLERS = {"toy_brick": ("toy_brick", "Fig. 5.23-5.24"), "satellite": ("satellite_cube_uncertain", "Fig. 5.21-5.22")}


#: argv prefixes that say where and how a job runs, not what it computes: launcher, threads, progress bars,
#: the seeded multiruns' skip_done (a relaunched seed keeps its evaluated models) and the sweeps' reuse_trained
#: (a model another sweep trained from the same inputs is copied: training is deterministic, skill_model/reuse.py)
PLACEMENT = ("hydra/launcher=", "hydra.launcher.", "threads=", "progress=", "skip_done=", "reuse_trained=")


@dataclass(frozen=True)
class Job:
    """One script run: ``argv`` (script path first) into ``out``; finished when ``out/marker`` exists, and every
    file of ``products`` that later jobs read from outside ``out`` (a dataset): a folder restored from the results
    archive (:mod:`reproduction.archive`) without its dataset is run again. Run again over a marker, the keys
    ``same_on_rerun`` of the marker's JSON must come out as they were (the runner stops otherwise): the jobs
    after it were made from the product it makes anew. ``needs`` names the earlier jobs whose files it reads (a
    sweep's models): the runner starts it only when they have finished, also where sweeps run side by side."""

    name: str
    section: str
    figure: str
    argv: tuple[str, ...]
    out: Path
    marker: str = "results.json"
    products: tuple[Path, ...] = ()
    same_on_rerun: tuple[str, ...] = ()
    root: Path | None = None  # the plan's out folder (make_plan), written as <out> in the definition
    needs: tuple[str, ...] = ()

    def definition(self) -> list[str]:
        """What the job computes: its arguments without the :data:`PLACEMENT` ones and with the plan's out folder
        written ``<out>`` — the same on every machine, clone and launcher. The runner records it with each run;
        a changed size config changes it (:func:`reproduction.runner.changed_jobs`)."""
        root = str(self.root) if self.root is not None else None
        return [a.replace(root, "<out>") if root else a for a in self.argv if not a.startswith(PLACEMENT)]

    @property
    def done(self) -> bool:
        return (self.out / self.marker).is_file() and all(p.is_file() for p in self.products)

    def command(self) -> list[str]:
        """The command line, run from the repository root."""
        return [sys.executable, *self.argv]

    def commands(self, limit_s: float) -> list[list[str]]:
        """What is left to run, in order: the command, and for a gathered sweep (``marker == "sweep.csv"``)
        ``scripts/plot_sweep.py`` after it (its boxplots at ``limit_s``)."""
        run = [self.command()] if self.has_work() else []
        return run + ([gather_command(self, limit_s)] if self.marker == "sweep.csv" else [])

    def has_work(self) -> bool:
        return not self.done


@dataclass(frozen=True)
class SeededMultirun(Job):
    """A Hydra multirun over training ``seeds`` whose jobs land in ``out/seed_<s>/<leaf>``, one per value.

    Each job's folder is named by its seed and swept value (``leaves``), never by the launch order, so adding
    seeds to a size keeps every finished job where it is; :meth:`command` sweeps only the seeds with a job
    left to run. Done when every job is evaluated (``results.json`` with its rates), and ``out/marker`` (the
    gathered sweep) if set.
    """

    marker: str | None = None
    seeds: tuple[int, ...] = ()
    leaves: tuple[str, ...] = ("",)

    def job_dir(self, seed: int, leaf: str) -> Path:
        return self.out / f"seed_{seed}" / leaf

    def pending_seeds(self) -> list[int]:
        return [s for s in self.seeds if not all(is_evaluated(self.job_dir(s, leaf)) for leaf in self.leaves)]

    @property
    def done(self) -> bool:
        return not self.pending_seeds() and (self.marker is None or (self.out / self.marker).is_file())

    def has_work(self) -> bool:
        return bool(self.pending_seeds())  # every model there: only the gather is left, if any

    def model_seconds(self) -> list[float]:
        """Seconds each finished model took to train and evaluate, from its ``results.json`` (training unless it
        was copied from another sweep's identical model, the reported evaluation and every variant unless they were
        copied with it; start-up not counted). Unlike the runner's record this survives a killed run."""
        out = []
        for model in self.finished_models():
            r = json.loads((model / "results.json").read_text())
            train = r.get("train") or {}
            trained_s = 0.0 if train.get("reused_from") else float(train.get("wall_s", 0.0))
            evaluated_s = 0.0 if r.get("evaluation_reused_from") else (
                float(r.get("wall_s", 0.0)) + sum(float(v.get("wall_s", 0.0)) for v in (r.get("variants") or {}).values()))
            out.append(trained_s + evaluated_s)
        return out

    def command(self) -> list[str]:
        """The multirun over the pending seeds (all of them when none is); the models of those seeds evaluated
        already (restored from the archive, or finished before a kill) are kept (``skip_done=true``)."""
        return [*super().command(), f"seed={_sweep_values(self.pending_seeds() or self.seeds)}", "skip_done=true"]

    def finished_models(self) -> list[Path]:
        """The folders of the models evaluated so far (:func:`assembly_common.results.is_evaluated`), in seed and
        value order."""
        return [self.job_dir(s, leaf) for s in self.seeds for leaf in self.leaves if is_evaluated(self.job_dir(s, leaf))]


def _overrides(prefix: str, values: Mapping) -> list[str]:
    out = []
    for k, v in values.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, Mapping) and v:
            out += _overrides(key, v)
        else:
            out.append(f"{key}={_hydra_value(v)}")
    return out


def _hydra_value(v) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if v is None:
        return "null"
    if isinstance(v, Mapping):
        return "{}" if not v else "{" + ",".join(f"{k}:{_hydra_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_hydra_value(x) for x in v) + "]"
    return str(v)


def _sweep_values(values: Sequence) -> str:
    """A Hydra sweep list ``a,b,"c,d"`` (values holding a comma are quoted)."""
    return ",".join(f'"{v}"' if "," in str(v) else str(v) for v in values)


def dataset_path(out: Path, family: str) -> Path:
    """Where the size's demonstrations of operator ``family`` go."""
    return out / "data" / f"demos_toy_brick_{family}.hdf5"


#: what a recording session re-recorded from its seed must reproduce (``record_demos.py``'s results.json)
SAME_SESSION = ("demos", "trials_started", "duration_quartiles_s", "duration_mean_s")


def training_session_drained(record: Mapping) -> bool:
    """Whether a size's training sessions (its ``record`` settings) were drained, each person's experience in
    session order (both :class:`warp_assembly.demos.recorder.RecordConfig` defaults): then they show the people's
    learning as recorded, and no separate drained session is needed for Fig. 5.2."""
    return bool(record.get("drain", True)) and bool(record.get("session_experience", True))


def sweep_names(size: Mapping, family: str) -> list[str]:
    """The section-5.1 sweeps ``size`` runs on operator ``family``: its ``sweeps``, in order, but those whose
    ``sweep_families_of`` entry leaves the family out."""
    only = size.get("sweep_families_of") or {}
    return [name for name in size["sweeps"] if family in only.get(name, size["sweep_families"])]


def make_plan(size: Mapping, out: Path, launcher: str = "joblib", n_jobs: int = 2, threads: int = 1) -> list[Job]:
    """All jobs of ``size`` (one entry of ``configs/reproduce.yaml``'s ``sizes``) writing below ``out``.

    Order: datasets and their analyses, the section-5.1 sweeps (Hydra multiruns on ``launcher`` with ``n_jobs`` side by
    side, then one gather job each; after the k sweep, its models decoded by least squares; after the memory sweep, its
    models run on their training windows) and the teachers on the same starts, the memory sweeps' losses on shared
    samples, the section-5.2 studies and experiments, the section-5.3 controllers.
    """
    out = Path(out)
    jobs: list[Job] = []
    common = ["progress=false"]
    for family, n in size["demos"].items():
        if not n:
            continue
        rec = size["record"]
        session = ("scripts/record_demos.py", "task=toy_brick", f"operator={family}", f"num_demos={n}",
                   f"num_worlds={rec['num_worlds']}", f"num_operators={rec['num_operators']}",
                   f"max_duration_s={rec['max_duration_s']}", f"seed={rec.get('seed', 0)}", *common)
        jobs.append(Job(f"demos_{family}", "data", "Fig. 5.1", (
            *session, f"drain={_hydra_value(bool(rec.get('drain', True)))}",
            f"session_experience={_hydra_value(bool(rec.get('session_experience', True)))}",
            f"dataset={dataset_path(out, family)}", f"hydra.run.dir={out / 'data' / family}"), out / "data" / family,
            products=(dataset_path(out, family),), same_on_rerun=SAME_SESSION))
        # the training demos' figures (Fig. 3.8-3.12, 5.1, 5.2) and how ambiguous their f_h is (section 3.2.4)
        job_out = out / "data" / f"analysis_{family}"
        jobs.append(Job(f"analyze_{family}", "data", "Fig. 3.9", (
            "scripts/analyze_dataset.py", f"dataset={dataset_path(out, family)}", "mask=train",
            *_overrides("", size.get("analysis") or {}), f"hydra.run.dir={job_out}"), job_out,
            needs=(f"demos_{family}",)))
        if training_session_drained(rec):
            continue  # Fig. 5.2 reads the training session itself
        # Fig. 5.2's learning effect from the same session drained (no slow trial cut off at the end) and with each
        # person's experience in session order, as people recording one trial after another would leave it (a size
        # that pins the old recorder, configs/reproduce.yaml, records its training datasets without either)
        drained = dataset_path(out, f"{family}_drained")
        jobs.append(Job(f"demos_drained_{family}", "data", "Fig. 5.2", (
            *session, "drain=true", "session_experience=true", f"dataset={drained}",
            f"hydra.run.dir={out / 'data' / f'{family}_drained'}"), out / "data" / f"{family}_drained",
            products=(drained,), same_on_rerun=SAME_SESSION))
        job_out = out / "data" / f"analysis_drained_{family}"
        jobs.append(Job(f"analyze_drained_{family}", "data", "Fig. 5.2", (
            "scripts/analyze_dataset.py", f"dataset={drained}", "mask=train", "modes_queries=0",
            f"hydra.run.dir={job_out}"), job_out, needs=(f"demos_drained_{family}",)))
    # the size's evaluation: without its variants for the teachers, with them for every skill
    eval_plain = _overrides("eval", {k: v for k, v in size["eval"].items() if k != "variants"})
    variants = size["eval"].get("variants") or []
    evaluation = [*eval_plain, *(["eval.variants=" + _hydra_value(list(variants))] if variants else [])]
    sizing = [*_overrides("train", size["train"]), *_overrides("skill", size.get("skill") or {}), *evaluation]
    launch = [f"hydra/launcher={launcher}"]
    if launcher == "joblib":
        launch.append(f"hydra.launcher.n_jobs={n_jobs}")
    seeds = tuple(int(x) for x in size["seeds"])
    for family in size["sweep_families"]:
        recorded = (f"demos_{family}",) if size["demos"].get(family) else ()  # else a dataset from elsewhere
        for name in sweep_names(size, family):
            values, (key, figure) = size["sweeps"][name], SWEEPS[name]
            sweep_dir = out / "5.1" / f"sweep_{name}_{family}"
            # a config group's choice, or the key's value: the job folder says what the job trained
            value = "${hydra:runtime.choices.skill}" if key == "skill" else "${" + key + "}"
            jobs.append(SeededMultirun(f"sweep_{name}_{family}", "5.1", figure, (
                "scripts/eval_skill.py", "--multirun", "--config-name", f"sweep/{name}", f"dataset={dataset_path(out, family)}",
                f"{key}={_sweep_values(values)}", f"threads={threads}", *sizing, *launch,
                f"reuse_trained={out / '5.1'}", f"hydra.sweep.dir={sweep_dir}",
                "hydra.sweep.subdir=seed_${seed}/" + f"{name}_{value}"), sweep_dir, marker="sweep.csv",
                seeds=seeds, leaves=tuple(f"{name}_{v}" for v in values), needs=recorded))
            if name == "memory":
                jobs.append(_windows_job(out, family, sweep_dir, values, seeds, eval_plain, threads, launch))
            if name == "k":
                jobs.append(_decoding_job(out, family, sweep_dir, values, seeds, evaluation, threads, launch))
                if 4 in [int(k) for k in values]:
                    jobs.append(_execution_job(out, family, sweep_dir, seeds, size["eval"], threads, launch))
        # the imitation-fidelity baseline: the demonstrators themselves on each training seed's starts, each
        # trial's person with the experience one of the training demos was recorded with
        job_out = out / "5.1" / f"teachers_{family}"
        jobs.append(SeededMultirun(f"teachers_{family}", "5.1", "ours (fidelity)", (
            "scripts/eval_skill.py", "--multirun", "policy=teachers", f"operator={family}",
            f"teachers.experience_from={dataset_path(out, family)}", f"threads={threads}",
            *eval_plain, *common,
            f"hydra.sweep.dir={job_out}", "hydra.sweep.subdir=seed_${seed}"), job_out, seeds=seeds, needs=recorded))
    if "memory" in size["sweeps"]:
        # Fig. 5.5's loss with every N scored on the same held-out samples (a model's own curve leaves out the first
        # N steps of each demo); after all the multiruns, which a cluster launcher runs side by side
        for family in size["sweep_families"]:
            job_out = out / "5.1" / f"memory_loss_{family}"
            jobs.append(Job(f"memory_loss_{family}", "5.1", "Fig. 5.5", (
                "scripts/memory_loss.py", f"sweep_dir={out / '5.1' / f'sweep_memory_{family}'}",
                f"seeds={_hydra_value(list(seeds))}", f"memories={_hydra_value(list(size['sweeps']['memory']))}",
                f"threads={threads}", f"hydra.run.dir={job_out}"), job_out, needs=(f"sweep_memory_{family}",)))
    scored = [name for name in ("k", "memory", "features", "quality", "baselines") if name in size["sweeps"]]
    if scored:
        # the thesis sweeps' held-out losses split into pushing and let-go steps (f_h = 0), every model of a sweep
        # on the same steps: the let-go steps, scored near the σ floor, dominate the mean of the training curves
        for family in size["sweep_families"]:
            job_out = out / "5.1" / f"loss_split_{family}"
            sweeps = [str(out / "5.1" / f"sweep_{name}_{family}") for name in scored]
            jobs.append(Job(f"loss_split_{family}", "5.1", "Fig. 5.4-5.6", (
                "scripts/loss_split.py", f"sweep_dirs={_hydra_value(sweeps)}", f"threads={threads}",
                f"hydra.run.dir={job_out}"), job_out, needs=tuple(f"sweep_{name}_{family}" for name in scored)))
    study_suffix = "_smoke" if size["studies"] == "smoke" else ""
    for name, figure in STUDIES.items():
        job_out = out / "5.2" / name
        jobs.append(Job(name, "5.2", figure, (f"scripts/study_{name}.py", "--config-name",
                                              f"study_{name}{study_suffix}", f"hydra.run.dir={job_out}"), job_out))
    for name, figure in EXPERIMENTS.items():
        job_out = out / "5.2" / name
        smoke = ["smoke=true"] if size["experiments"] == "smoke" else []
        jobs.append(Job(name, "5.2", figure, (f"scripts/exp_{name}.py", *smoke, f"hydra.run.dir={job_out}"), job_out))
    ctl = size["controller"]
    for name, (task, figure) in CONTROLLERS.items():
        job_out = out / "5.3" / name
        jobs.append(Job(f"controller_{name}", "5.3", figure, (
            "scripts/eval_skill_controller.py", f"task={task}", f"trials={ctl['trials']}", f"batch={ctl['batch']}",
            f"time_limit={_controller_time_limit(ctl['time_limit'], name)}", f"threads={threads}", *common,
            f"hydra.run.dir={job_out}"), job_out))
    check_needs(jobs)
    return [replace(job, root=out) for job in jobs]


def check_needs(jobs: Sequence[Job]) -> None:
    """Raise ``ValueError`` unless every job's ``needs`` names a job before it in ``jobs``: the runner starts
    jobs in this order, and a job waiting on one queued after it would wait for ever."""
    earlier: set[str] = set()
    for job in jobs:
        missing = [n for n in job.needs if n not in earlier]
        if missing:
            raise ValueError(f"job {job.name} needs {missing}, which no job before it is")
        earlier.add(job.name)


def _decoding_job(out: Path, family: str, sweep_dir: Path, ks: Sequence, seeds: tuple[int, ...],
                  evaluation: list[str], threads: int, launch: list[str]) -> SeededMultirun:
    """Section 3.3.5: the k sweep's models decoded by the least-squares estimate (``eval.mode=mean``) instead of
    sampling, on the same starts (the same seeds) and with the same ``evaluation`` overrides, one job per model."""
    job_out = out / "5.1" / f"decoding_{family}"
    return SeededMultirun(f"decoding_{family}", "5.1", "section 3.3.5", (
        "scripts/eval_skill.py", "--multirun", f"checkpoint={sweep_dir}/seed_${{seed}}/k_${{k}}/checkpoint.pt",
        f"+k={_sweep_values(ks)}", f"threads={threads}", *evaluation, "eval.mode=mean", "progress=false", *launch,
        f"hydra.sweep.dir={job_out}", "hydra.sweep.subdir=seed_${seed}/k_${k}"), job_out,
        seeds=seeds, leaves=tuple(f"k_{k}" for k in ks), needs=(sweep_dir.name,))


def _windows_job(out: Path, family: str, sweep_dir: Path, memories: Sequence, seeds: tuple[int, ...],
                 evaluation: list[str], threads: int, launch: list[str]) -> SeededMultirun:
    """Fig. 5.5 once more: the memory sweep's models run on the windows they were trained on
    (``eval.window=trained``, :mod:`skill_model.window_policy`) instead of with their state carried from the
    rollout's start, on the same reported starts (the same seeds), one job per model, no training."""
    job_out = out / "5.1" / f"windows_{family}"
    return SeededMultirun(f"windows_{family}", "5.1", "Fig. 5.5", (
        "scripts/eval_skill.py", "--multirun", f"checkpoint={sweep_dir}/seed_${{seed}}/memory_${{memory}}/checkpoint.pt",
        f"+memory={_sweep_values(memories)}", f"threads={threads}", *evaluation, "eval.window=trained", "progress=false",
        *launch, f"hydra.sweep.dir={job_out}", "hydra.sweep.subdir=seed_${seed}/memory_${memory}"), job_out,
        seeds=seeds, leaves=tuple(f"memory_{n}" for n in memories), needs=(sweep_dir.name,))


def _controller_time_limit(limits, name: str) -> float:
    """s: the controller trials' time limit, one for all (a number) or per controller (``{toy_brick: 20, ...}``)."""
    if not isinstance(limits, Mapping):
        return float(limits)
    if name not in limits:
        raise ValueError(f"controller.time_limit names no limit for the {name!r} controller; give one of each of "
                         f"{sorted(CONTROLLERS)} or a single number")
    return float(limits[name])


def gather_command(job: Job, limit_s: float) -> list[str]:
    """The command that writes a finished sweep's ``sweep.csv``/``sweep.png`` (``scripts/plot_sweep.py``)."""
    return [sys.executable, "scripts/plot_sweep.py", str(job.out), "--limit", f"{limit_s:g}"]


def _execution_job(out: Path, family: str, sweep_dir: Path, seeds: tuple[int, ...], evaluation: Mapping,
                   threads: int, launch: list[str]) -> SeededMultirun:
    """Fig. 5.3: the thesis' skill (k = 4 of the k sweep) from the thesis' fixed start, as many rollouts as the
    size's fixed-start variant, with every rollout's goal-distance curve written (``eval.curves=true``) so that
    the plateaus where it jams can be read off (:mod:`skill_model.plateaus`)."""
    job_out = out / "5.1" / f"execution_{family}"
    fixed = next((v for v in evaluation.get("variants") or [] if v.get("starts") == "fixed"), {})
    rollouts = int(fixed.get("rollouts", 30))
    return SeededMultirun(f"execution_{family}", "5.1", "Fig. 5.3", (
        "scripts/eval_skill.py", "--multirun", f"checkpoint={sweep_dir}/seed_${{seed}}/k_4/checkpoint.pt",
        f"threads={threads}", "eval.starts=fixed", f"eval.rollouts={rollouts}", f"eval.batch={rollouts}",
        f"eval.time_limits={_hydra_value(list(evaluation['time_limits']))}", "eval.record_worlds=0",
        "eval.curves=true", "progress=false", *launch, f"hydra.sweep.dir={job_out}", "hydra.sweep.subdir=seed_${seed}"),
        job_out, seeds=seeds, needs=(sweep_dir.name,))
