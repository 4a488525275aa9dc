"""The results archive: the small files of every finished job, kept in the repository beside the code.

A reproduction's output folder (``outputs/reproduce/<size>``) holds datasets, checkpoints and full-size figures
(hundreds of MB at full size) on one machine, and a size takes longer than one machine may be kept. The archive
(the size's ``archive`` in ``configs/reproduce.yaml``, e.g. ``results/full``) keeps what the results page and a
resumed run read, at the same relative paths: every JSON, CSV and YAML file of a finished job (results, rollouts,
curves, Hydra's overrides; not its machine-specific ``hydra.yaml``), the job's figures down to
:data:`FIGURE_DEPTH` folders, scaled down (:func:`assembly_common.plotting.small_png_copy`), and each trained
model's inference form (``skill.pt`` beside its ``checkpoint.pt``, ≈ 65 KB: weights and standardisation without
optimiser state, :func:`skill_model.checkpoint.export_inference_checkpoint`), so the models themselves outlive the
machine that trained them and evaluate anywhere (``python scripts/eval_skill.py <folder>/skill.pt``). :func:`restore`
copies it into a fresh output folder, where an archived job counts as done; a data job whose dataset is absent
runs again (:attr:`reproduction.plan.Job.products`), re-recording it from its seed.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import warnings
from collections.abc import Iterator
from pathlib import Path

from assembly_common.atomic_io import atomic_write_bytes
from assembly_common.plotting import small_png_copy
from reproduction.plan import Job, SeededMultirun
from reproduction.runner import RECORD_FILE
from skill_model.checkpoint import CHECKPOINT_NAME, SHIPPED_NAME, CheckpointError, export_inference_checkpoint

#: kept as they are
TEXT_SUFFIXES = (".json", ".csv", ".yaml", ".md")
#: Hydra's record of the launching machine (paths, launcher, environment): large and read by nothing here
SKIPPED_NAMES = ("hydra.yaml",)
#: PNGs at most this many path parts below a job's folder: its own figures and a seed's (``seed_0/distance.png``),
#: not the per-model figures of a sweep (``seed_0/k_4/curve.png``), which nothing on the page reads
FIGURE_DEPTH = 2
#: infixes of the folders :func:`archive_job` builds and retires beside a job's archive (left by a kill)
_SCRATCH = (".archiving-", ".retired-")


def archived_files(folder: Path, figure_depth: int = FIGURE_DEPTH) -> Iterator[Path]:
    """The files of a job's folder (or of one of its models, ``figure_depth`` reduced by the model's depth)
    that the archive keeps, in sorted order."""
    for path in sorted(folder.rglob("*")):
        if not path.is_file() or path.name in SKIPPED_NAMES:
            continue
        if path.suffix in TEXT_SUFFIXES or path.name == SHIPPED_NAME or (
                path.suffix == ".png" and len(path.relative_to(folder).parts) <= figure_depth):
            yield path


def archive_job(job: Job, out: Path, archive: Path) -> int:
    """Copy a finished job's kept files from ``out`` to the same place below ``archive``; returns how many.

    A job not done is left out, but for a sweep (a seeded multirun) still running or killed: its models evaluated
    so far are archived one by one (each folder with its ``results.json``), so that another machine relaunches
    their seeds keeping them (``skip_done``). Nothing is copied where the archived record (the job's
    ``reproduce_job.json``, a model's ``results.json``) equals the one here (archived already) but the shipped
    models the archive still lacks (:func:`_ship_models`). A folder's earlier
    archive is replaced as a whole, built beside it first, so a kill leaves the old one or the new one; a lock on
    the archive keeps two runs (a size running, ``only=[]`` beside it) from replacing it at once.
    """
    if not job.done and not isinstance(job, SeededMultirun):
        return 0
    archive.mkdir(parents=True, exist_ok=True)
    with open(archive / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if job.done:
            return _replace(job.out, archive / job.out.relative_to(out), RECORD_FILE, FIGURE_DEPTH)
        return sum(_replace(model, archive / model.relative_to(out), "results.json",
                            FIGURE_DEPTH - len(model.relative_to(job.out).parts))
                   for model in job.finished_models())


def _replace(src_dir: Path, dst: Path, record: str, figure_depth: int) -> int:
    """``dst`` becomes the kept files of ``src_dir``, unless its ``record`` file is the same already."""
    if (src_dir / record).is_file() and (dst / record).is_file() and \
            (dst / record).read_bytes() == (src_dir / record).read_bytes():
        return _ship_models(src_dir, dst)  # an archive from before models were shipped gains them
    tmp, old = (dst.with_name(f".{dst.name}{_SCRATCH[0]}{os.getpid()}"),
                dst.with_name(f".{dst.name}{_SCRATCH[1]}{os.getpid()}"))
    shutil.rmtree(tmp, ignore_errors=True)
    n = 0
    for src in archived_files(src_dir, figure_depth):
        target = tmp / src.relative_to(src_dir)
        target.parent.mkdir(parents=True, exist_ok=True)
        if src.suffix == ".png":
            small_png_copy(src, target)
        else:
            shutil.copyfile(src, target)
        n += 1
    n += _ship_models(src_dir, tmp)
    if dst.exists():
        os.replace(dst, old)
    dst.parent.mkdir(parents=True, exist_ok=True)
    os.replace(tmp, dst)
    shutil.rmtree(old, ignore_errors=True)
    return n


def _ship_models(src_dir: Path, dst: Path) -> int:
    """Write the inference form (:data:`SHIPPED_NAME`) of every training checkpoint below ``src_dir`` to the same
    place below ``dst`` where that lacks it; returns how many. The same checkpoint gives the same bytes, so a model
    copied from another sweep (``reuse_trained``) ships the same file (one blob in git). A checkpoint that does not
    load is named in a warning and left out."""
    n = 0
    for checkpoint in sorted(src_dir.rglob(CHECKPOINT_NAME)):
        target = dst / checkpoint.parent.relative_to(src_dir) / SHIPPED_NAME
        if target.exists():
            continue
        try:
            export_inference_checkpoint(checkpoint, target)
            n += 1
        except CheckpointError as e:  # the results stand without it; the run goes on
            warnings.warn(f"the archive keeps no model for {checkpoint.parent}: {e}", stacklevel=2)
    return n


def restore(archive: Path, out: Path) -> int:
    """Copy every archived file that ``out`` lacks into ``out``; returns how many (0 without an archive)."""
    if not archive.is_dir():
        return 0
    n = 0
    for src in sorted(archive.rglob("*")):
        rel = src.relative_to(archive)
        if src.is_file() and rel.parts != (".lock",) and not any(x in part for part in rel.parts for x in _SCRATCH):
            target = out / rel
            if not target.exists():
                atomic_write_bytes(target, lambda fh, src=src: fh.write(src.read_bytes()))
                n += 1
    return n
