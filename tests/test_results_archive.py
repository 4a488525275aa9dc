"""reproduction.archive: a finished job's small files survive the machine, and a fresh folder resumes from them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from PIL import Image

from reproduction.archive import archive_job, restore
from reproduction.plan import Job, SeededMultirun
from reproduction.runner import RECORD_FILE, run_jobs
from skill_model.checkpoint import load_checkpoint, load_skill_model, model_payload, save_checkpoint
from skill_model.model import ModelConfig
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model

_DEMOS = synthetic_demos(2, 0, 20, 20)


def _finished_sweep(out: Path) -> SeededMultirun:
    """A k sweep of two seeds x two values as a run leaves it: per-model results, rollouts, (training) checkpoints,
    Hydra's files and figures, the gathered sweep and the runner's record."""
    sweep = SeededMultirun("sweep_k_default", "5.1", "Fig. 5.4", ("x",), out / "5.1" / "sweep_k_default",
                           marker="sweep.csv", seeds=(0, 2), leaves=("k_1", "k_4"))
    for seed in sweep.seeds:
        for leaf in sweep.leaves:
            d = sweep.job_dir(seed, leaf)
            (d / ".hydra").mkdir(parents=True)
            (d / "results.json").write_text(json.dumps({"seed": seed, "leaf": leaf, "success_rate": 0.5}))
            (d / "rollouts.csv").write_text("start,success\n0,1\n")
            model = build_model(ModelConfig(units=4, k=int(leaf[2:]), stride=2), _DEMOS, seed=seed)
            save_checkpoint(d / "checkpoint.pt", {**model_payload(model), "optimiser": {"state": {}}, "iteration": 7})
            (d / ".hydra" / "overrides.yaml").write_text(f"- seed={seed}\n")
            (d / ".hydra" / "hydra.yaml").write_text("hydra: {runtime: {cwd: /somewhere/else}}\n")
            Image.new("RGB", (100, 50)).save(d / "curve.png")
    Image.new("RGB", (1600, 800), "white").save(sweep.out / "sweep.png")
    (sweep.out / "sweep.csv").write_text("k,success\n1,0.5\n")
    (sweep.out / RECORD_FILE).write_text(json.dumps({"commit": "aaa", "wall_s": 10.0}))
    return sweep


def _files(root: Path) -> set[str]:
    return {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()}


def test_a_finished_job_is_archived_small_and_restored_as_done(tmp_path):
    out, archive, fresh = tmp_path / "out", tmp_path / "archive", tmp_path / "fresh"
    sweep = _finished_sweep(out)
    assert archive_job(sweep, out, archive) == 19
    kept = _files(archive / "5.1" / "sweep_k_default")
    assert {"sweep.csv", "sweep.png", RECORD_FILE, "seed_2/k_4/results.json", "seed_2/k_4/rollouts.csv",
            "seed_0/k_1/.hydra/overrides.yaml", "seed_0/k_1/skill.pt"} <= kept
    assert not [f for f in kept if f.endswith(("checkpoint.pt", "hydra.yaml", "curve.png"))]  # bulky, machine's
    with Image.open(archive / "5.1" / "sweep_k_default" / "sweep.png") as im:
        assert im.width == 760
    # another machine: the archive alone makes the sweep done there, with the same results and the same models
    assert restore(archive, fresh) == 19 and restore(archive, fresh) == 0
    moved = SeededMultirun(**{**sweep.__dict__, "out": fresh / "5.1" / "sweep_k_default"})
    assert moved.done and not moved.pending_seeds()
    assert (moved.job_dir(2, "k_4") / "results.json").read_text() == (sweep.job_dir(2, "k_4") / "results.json").read_text()
    shipped, trained = moved.job_dir(2, "k_4") / "skill.pt", sweep.job_dir(2, "k_4") / "checkpoint.pt"
    assert "optimiser" not in load_checkpoint(shipped) and load_checkpoint(shipped)["iteration"] == 7
    for name, weights in load_skill_model(trained).state_dict().items():
        torch.testing.assert_close(load_skill_model(shipped).state_dict()[name], weights, rtol=0, atol=0)


def test_the_archive_ships_each_model_once_and_the_same_bytes_for_a_copy(tmp_path):
    """An archive written before models were shipped gains them without being rebuilt; a model copied from another
    folder ships the same file; a checkpoint that does not load is named, and its results are kept."""
    out, archive = tmp_path / "out", tmp_path / "archive"
    sweep = _finished_sweep(out)
    archive_job(sweep, out, archive)
    kept = archive / "5.1" / "sweep_k_default"
    for seed in sweep.seeds:
        (kept / f"seed_{seed}" / "k_1" / "skill.pt").unlink()
    (kept / "sweep.csv").write_text("left as archived\n")
    assert archive_job(sweep, out, archive) == 2  # the same record: only the two models it lacked
    assert (kept / "sweep.csv").read_text() == "left as archived\n" and (kept / "seed_0" / "k_1" / "skill.pt").is_file()
    copy = out / "5.1" / "sweep_features_default" / "seed_0" / "features_x"
    copy.mkdir(parents=True)
    (copy / "checkpoint.pt").write_bytes((sweep.job_dir(0, "k_4") / "checkpoint.pt").read_bytes())
    (copy / "results.json").write_text(json.dumps({"success_rate": 0.5}))
    features = SeededMultirun("sweep_features_default", "5.1", "Fig. 5.6", ("x",), copy.parents[1],
                              marker="sweep.csv", seeds=(0,), leaves=("features_x",))
    assert archive_job(features, out, archive) == 2  # results.json and skill.pt
    assert (archive / copy.relative_to(out) / "skill.pt").read_bytes() == (kept / "seed_0" / "k_4" / "skill.pt").read_bytes()
    (sweep.job_dir(2, "k_4") / "checkpoint.pt").write_bytes(b"\0" * 100)  # cut short
    (sweep.out / RECORD_FILE).write_text(json.dumps({"commit": "bbb", "wall_s": 20.0}))
    with pytest.warns(UserWarning, match="keeps no model for .*seed_2/k_4"):
        assert archive_job(sweep, out, archive) == 18
    assert (kept / "seed_2" / "k_4" / "results.json").is_file() and not (kept / "seed_2" / "k_4" / "skill.pt").exists()


def test_the_archive_follows_the_jobs_record_and_skips_unfinished_jobs(tmp_path):
    out, archive = tmp_path / "out", tmp_path / "archive"
    sweep = _finished_sweep(out)
    archive_job(sweep, out, archive)
    assert archive_job(sweep, out, archive) == 0  # the same record: archived already
    (sweep.job_dir(0, "k_1") / "rollouts.csv").unlink()  # a rerun (seeds added) that no longer writes a file
    (sweep.out / RECORD_FILE).write_text(json.dumps({"commit": "bbb", "wall_s": 20.0}))
    assert archive_job(sweep, out, archive) == 18
    assert "seed_0/k_1/rollouts.csv" not in _files(archive / "5.1" / "sweep_k_default")  # replaced as a whole
    assert not [p for p in (archive / "5.1").iterdir() if p.name.startswith(".")]  # no scratch folders left
    (sweep.job_dir(2, "k_4") / "results.json").unlink()  # a seed not finished: nothing is archived
    (sweep.out / RECORD_FILE).write_text(json.dumps({"commit": "ccc", "wall_s": 30.0}))
    assert archive_job(sweep, out, archive) == 0
    assert json.loads((archive / "5.1" / "sweep_k_default" / RECORD_FILE).read_text())["commit"] == "bbb"
    data = Job("demos_default", "data", "Fig. 5.1", ("x",), out / "data" / "default",
               products=(out / "data" / "demos.hdf5",))
    data.out.mkdir(parents=True)
    (data.out / "results.json").write_text("{}")
    assert archive_job(data, out, archive) == 0  # without its dataset it is not done


def test_the_runner_hands_over_each_job_as_it_runs_and_when_it_finished(tmp_path):
    """``on_progress`` sees every job that ran to done when it finishes, a long one also while it runs, and no
    job that was done already or failed."""
    def writes(result: Path, sleep_s: float = 0.0) -> tuple[str, ...]:
        return ("-c", f"import pathlib, time; time.sleep({sleep_s}); p = pathlib.Path({str(result)!r}); "
                      "p.parent.mkdir(parents=True, exist_ok=True); p.write_text('{}')")

    ran = Job("ran", "data", "-", writes(tmp_path / "a" / "results.json"), tmp_path / "a")
    done = Job("done", "data", "-", writes(tmp_path / "b" / "results.json"), tmp_path / "b")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "results.json").write_text("{}")
    failed = Job("failed", "data", "-", ("-c", "raise SystemExit(3)"), tmp_path / "c")
    seen = []
    outcomes = run_jobs([ran, done, failed], tmp_path / "logs", limit_s=1.0, progress=False, on_progress=seen.append)
    assert [o.status for o in outcomes] == ["ran", "done", "failed"] and seen == [ran]
    slow = Job("slow", "data", "-", writes(tmp_path / "d" / "results.json", 1.5), tmp_path / "d")
    seen.clear()
    run_jobs([slow], tmp_path / "logs", limit_s=1.0, progress=False, on_progress=seen.append, poll_s=0.25)
    assert len(seen) >= 4 and set(seen) == {slow}  # polled while sleeping, then once when finished


def test_a_sweep_cut_off_keeps_its_evaluated_models(tmp_path):
    """A sweep killed half-way: its evaluated models are archived one by one (per-model figures left out), and
    restored elsewhere they stand as evaluated while their seed is still pending."""
    out, archive, fresh = tmp_path / "out", tmp_path / "archive", tmp_path / "fresh"
    sweep = _finished_sweep(out)
    (sweep.out / "sweep.csv").unlink()
    (sweep.out / RECORD_FILE).unlink()
    (sweep.job_dir(2, "k_4") / "results.json").unlink()  # in training when the machine went
    assert not sweep.done and archive_job(sweep, out, archive) == 3 * 4  # three models: results, rollouts,
    # overrides and the model itself
    kept = _files(archive / "5.1" / "sweep_k_default")
    assert "seed_2/k_1/results.json" in kept and not [f for f in kept if f.startswith("seed_2/k_4")]
    assert not [f for f in kept if f.endswith((".png", "checkpoint.pt", "hydra.yaml"))]
    assert archive_job(sweep, out, archive) == 0  # the same models: archived already
    restore(archive, fresh)
    moved = SeededMultirun(**{**sweep.__dict__, "out": fresh / "5.1" / "sweep_k_default"})
    assert moved.pending_seeds() == [2] and len(moved.finished_models()) == 3
    assert moved.command()[-2:] == ["seed=2", "skip_done=true"]  # its evaluated k = 1 is kept, k = 4 runs


def test_a_model_without_its_evaluation_is_not_taken_as_evaluated(tmp_path):
    """Only a results.json with success rates marks a model evaluated: the training-only results.json that older
    code left in a model killed during evaluation, or a half-written file, leaves its seed pending and unarchived."""
    out, archive = tmp_path / "out", tmp_path / "archive"
    sweep = _finished_sweep(out)
    (sweep.out / "sweep.csv").unlink()
    (sweep.job_dir(0, "k_4") / "results.json").write_text(json.dumps({"best_eval_loss": 1.0, "iterations": 5}))
    (sweep.job_dir(2, "k_1") / "results.json").write_text('{"success_rate": 0.')
    assert sweep.pending_seeds() == [0, 2] and not sweep.done
    assert sweep.finished_models() == [sweep.job_dir(0, "k_1"), sweep.job_dir(2, "k_4")]
    assert archive_job(sweep, out, archive) == 2 * 4


def test_a_data_job_made_anew_must_come_out_as_archived(tmp_path):
    """A recording restored without its dataset runs again; if it comes out otherwise than the results the later
    jobs were made from, the runner stops rather than mix two datasets."""
    import pytest

    dataset, marker = tmp_path / "demos.hdf5", tmp_path / "data" / "results.json"

    def recording(quartiles: list[float]) -> Job:
        code = (f"import json, pathlib; pathlib.Path({str(dataset)!r}).write_bytes(b'h5'); "
                f"p = pathlib.Path({str(marker)!r}); p.parent.mkdir(parents=True, exist_ok=True); "
                f"p.write_text(json.dumps({{'demos': 4, 'duration_quartiles_s': {quartiles}}}))")
        return Job("demos_default", "data", "Fig. 5.1", ("-c", code), marker.parent, products=(dataset,),
                   same_on_rerun=("demos", "duration_quartiles_s"))

    marker.parent.mkdir(parents=True)
    marker.write_text(json.dumps({"demos": 4, "duration_quartiles_s": [1.0, 2.0, 3.0], "wall_s": 9.0}))  # restored
    assert [o.status for o in run_jobs([recording([1.0, 2.0, 3.0])], tmp_path / "logs", 1.0, progress=False)] == ["ran"]
    dataset.unlink()
    with pytest.raises(RuntimeError, match="came out otherwise"):
        run_jobs([recording([1.0, 2.5, 3.0])], tmp_path / "logs", 1.0, progress=False)


def test_a_job_run_with_other_settings_is_named_wherever_it_ran(tmp_path):
    """A job's definition ignores where and how it ran (folder, clone, launcher, threads) but not what it
    computes; a folder whose record holds another definition than the size now asks for is reported."""
    import yaml

    from reproduction.plan import make_plan
    from reproduction.runner import _record_run, changed_jobs

    root = Path(__file__).resolve().parents[1]
    size = yaml.safe_load((root / "configs" / "reproduce.yaml").read_text())["sizes"]["full"]
    here = make_plan(size, tmp_path / "a")
    there = make_plan(size, tmp_path / "b", launcher="submitit_slurm", n_jobs=16, threads=4)
    assert [j.definition() for j in here] == [j.definition() for j in there]
    longer = make_plan({**size, "train": {**size["train"], "iterations": 30000}}, tmp_path / "a")
    differ = {j.name for j, k in zip(here, longer) if j.definition() != k.definition()}
    assert "sweep_k_default" in differ and "demos_default" not in differ and "heatmaps" not in differ
    k_sweep = next(j for j in here if j.name == "sweep_k_default")
    k_sweep.out.mkdir(parents=True)
    _record_run(k_sweep.out / RECORD_FILE, "aaa", 10.0, k_sweep.definition())
    assert changed_jobs(here) == {}
    (was, now), = changed_jobs(longer).values()
    assert was == ["train.iterations=20000"] and now == ["train.iterations=30000"]
    _record_run(k_sweep.out / RECORD_FILE, "bbb", 5.0)  # a later run without a definition keeps the first's
    assert json.loads((k_sweep.out / RECORD_FILE).read_text())["definition"] == k_sweep.definition()
