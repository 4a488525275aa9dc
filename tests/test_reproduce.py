"""reproduction: bootstrap intervals, the verdict rules on made-up sweeps, and scripts/reproduce.py at smoke size."""

from __future__ import annotations

import json
import os
import re
import subprocess
import time
import sys
from pathlib import Path

import numpy as np
import pytest

from reproduction.findings import all_findings, check_modes, check_sweeps, teachers_rates
from reproduction.plan import SeededMultirun, make_plan, sweep_names, training_session_drained
from reproduction.stats import bootstrap_rate

ROOT = Path(__file__).resolve().parents[1]


def test_bootstrap_interval_covers_and_narrows_with_more_starts():
    rng = np.random.default_rng(0)
    small = bootstrap_rate([rng.random(50) < 0.6])
    large = bootstrap_rate([rng.random(2000) < 0.6])
    assert small.low <= 0.6 <= small.high and large.low <= 0.6 <= large.high
    assert (large.high - large.low) < 0.5 * (small.high - small.low)
    same = [np.arange(100) < 60]
    assert bootstrap_rate(same, seed=1) == bootstrap_rate(same, seed=1)  # seeded: reproducible


def test_bootstrap_over_seeds_is_wider_when_seeds_disagree():
    starts = 400
    agree = [np.arange(starts) < 200] * 3
    disagree = [np.arange(starts) < 40, np.arange(starts) < 200, np.arange(starts) < 360]
    a, d = bootstrap_rate(agree), bootstrap_rate(disagree)
    assert a.value == pytest.approx(0.5) and d.value == pytest.approx(0.5)
    assert (d.high - d.low) > 3 * (a.high - a.low)
    assert d.seeds == 3 and d.n == 3 * starts


def _rollouts_csv(path: Path, success: np.ndarray, limits=("12s", "20s")) -> None:
    header = ["rollout", "time_to_success_s", *[f"success_{lim}" for lim in limits]]
    rows = [[i, 5.0 if s else "inf", *[str(bool(s))] * len(limits)] for i, s in enumerate(success)]
    path.write_text("\n".join(",".join(map(str, r)) for r in [header, *rows]) + "\n")


def _fake_job(root: Path, num: int, overrides: dict, loss: float | None, success: np.ndarray, limits=("12s", "20s"),
              variants: dict | None = None, wrench: dict | None = None, units: int | None = None):
    """A finished sweep job; ``loss=None``: an evaluation of a model trained elsewhere (no curve, ``train: null``)."""
    d = root / f"seed_{overrides.get('seed', 0)}" / str(num)
    (d / ".hydra").mkdir(parents=True)
    (d / ".hydra" / "overrides.yaml").write_text("".join(f"- {k}={v}\n" for k, v in overrides.items()))
    if loss is not None:
        (d / "curve.csv").write_text("iteration,train_loss,eval_loss,eval_mse,wall_s\n0,1,1,1,0\n10,1,%g,1,1\n" % loss)
    _rollouts_csv(d / "rollouts.csv", success, limits)
    for name, v_success in (variants or {}).items():
        _rollouts_csv(d / f"rollouts_{name}.csv", v_success, limits)
    train = None if loss is None else {"best_eval_loss": loss, "model": {"units": units}}
    (d / "results.json").write_text(json.dumps({"train": train, "wrench": wrench, "variants": {
        name: {"rollouts_csv": f"/elsewhere/rollouts_{name}.csv"} for name in (variants or {})}}))


@pytest.mark.parametrize("k1_succeeds", [False, True])
def test_k_sweep_verdict_follows_the_data(tmp_path, k1_succeeds):
    """Fig. 5.4's two findings: a falling, saturating loss, and k = 1 failing while k = 4 is best."""
    sweep = tmp_path / "5.1" / "sweep_k_default"
    rng = np.random.default_rng(0)
    losses = {1: 4.0, 2: 2.0, 4: 1.0, 8: 0.5, 16: 0.48, 32: 0.47}
    rates = {1: 0.6 if k1_succeeds else 0.02, 2: 0.4, 4: 0.6, 8: 0.55, 16: 0.5, 32: 0.5}
    for i, k in enumerate(losses):
        _fake_job(sweep, i, {"skill.k": k, "seed": 0}, losses[k], rng.random(300) < rates[k])
    found = {f.key.split(":")[0]: f for f in check_sweeps(tmp_path, "default")}
    assert found["k_loss"].verdict == "holds", found["k_loss"]
    assert found["k_sim"].verdict == ("partly" if k1_succeeds else "holds"), found["k_sim"]
    assert found["memory_loss"].verdict == "not run" and found["fidelity"].verdict == "not run"


@pytest.mark.parametrize("split", [True, False])
def test_k_loss_cites_the_pushing_and_let_go_steps_apart_without_changing_its_verdict(tmp_path, split):
    sweep = tmp_path / "5.1" / "sweep_k_default"
    rng = np.random.default_rng(0)
    losses = {1: 4.0, 2: 2.0, 4: 1.0, 8: 0.5, 16: 0.48}
    for i, k in enumerate(losses):
        _fake_job(sweep, i, {"skill.k": k, "seed": 0}, losses[k], rng.random(100) < 0.5)
    if split:
        job = tmp_path / "5.1" / "loss_split_default"
        job.mkdir(parents=True)
        models = {f"k_{k}": {"push_loss": 5.0 - 0.1 * i, "let_go_loss": -30.0 - i} for i, k in enumerate(losses)}
        (job / "results.json").write_text(json.dumps({"sweeps": {"sweep_k_default": {
            "pivots": 1234, "let_go_share": 0.12, "models": models}}}))
        (job / "loss_split.png").write_bytes(b"png")
    f = next(f for f in check_sweeps(tmp_path, "default") if f.key == "k_loss:default")
    assert f.verdict == "holds"
    assert ("on the 88% where the person pushes 1: 5.00, 2: 4.90, 4: 4.80, 8: 4.70, 16: 4.60; on the 12% where they have "
            "let go" in f.evidence) == split
    assert ("Spearman on the pushing steps: -1.00" in f.evidence) == split
    assert any(p.name == "loss_split.png" for p in f.figures) == split


@pytest.mark.parametrize("shared_falls, verdict", [(True, "holds"), (False, "does not"), (None, "not run")])
def test_memory_loss_verdict_reads_the_shared_pivots_not_the_own_curves(tmp_path, shared_falls, verdict):
    """Fig. 5.5: each model's own curve is scored where its N allows, so its best loss (here rising with N) is not
    the verdict's evidence; the losses of scripts/memory_loss.py on pivots shared by every N are."""
    rng = np.random.default_rng(2)
    memories = (1, 5, 25)
    sweep = tmp_path / "5.1" / "sweep_memory_default"
    for i, n in enumerate(memories):
        _fake_job(sweep, i, {"train.memory": n, "seed": 0}, -1.0 + 0.2 * i, rng.random(300) < 0.5)
    if shared_falls is not None:
        job = tmp_path / "5.1" / "memory_loss_default"
        job.mkdir(parents=True)
        mean = {n: (-0.3 * i if shared_falls else 0.3 * i) for i, n in enumerate(memories)}
        rows = [f"0,{n},{d},{mean[n] + 0.01 * d}" for n in memories for d in range(20)]
        (job / "demo_losses.csv").write_text("seed,memory,demo,loss\n" + "\n".join(rows) + "\n")
        (job / "results.json").write_text(json.dumps({"closed_loop_s": 12.0, "carried_loss": {"1": 2.5, "5": 0.1,
                                                                                               "25": -0.2}}))
    found = {f.key.split(":")[0]: f for f in check_sweeps(tmp_path, "default")}
    f = found["memory_loss"]
    assert f.verdict == verdict, f
    assert f.jobs == ("sweep_memory_default", "memory_loss_default")
    # the success finding does not wait for it, and cites the closed-loop view when it is there
    sim = found["memory_sim"]
    assert sim.verdict != "not run" and sim.jobs == ("sweep_memory_default",)
    assert ("first 12 s is N=1: 2.500, N=5: 0.100, N=25: -0.200" in sim.evidence) == (shared_falls is not None)
    if shared_falls:
        assert "N=25: -0.505 (-0.600 [-0.600, -0.600] to N=1)" in f.ours and "20 held-out demos" in f.evidence
        assert "N=1: -1.000, N=5: -0.800, N=25: -0.600 (ρ = 1.00)" in f.evidence  # the own curves, reported beside


@pytest.mark.parametrize("n1_on_windows, verdict", [(0.02, "holds"), (0.6, "does not")])
def test_memory_window_verdict_compares_each_model_both_ways(tmp_path, n1_on_windows, verdict):
    """Fig. 5.5 with the memory models on their training windows (the windows job: ``+memory`` overrides, no
    training) against their own evaluation with the state carried from the start, on the same starts."""
    for i, (n, carried, windowed) in enumerate([(1, 0.02, n1_on_windows), (5, 0.3, 0.6), (25, 0.6, 0.6)]):
        _fake_job(tmp_path / "5.1" / "sweep_memory_default", i, {"train.memory": n, "seed": 0}, -1.0,
                  np.arange(300) < 300 * carried)
        _fake_job(tmp_path / "5.1" / "windows_default", i, {"+memory": n, "seed": 0}, None,
                  np.arange(300) < 300 * windowed)
    found = {f.key.split(":")[0]: f for f in check_sweeps(tmp_path, "default")}
    f = found["memory_window"]
    assert f.verdict == verdict, f
    assert f.jobs == ("sweep_memory_default", "windows_default") and f.figures[0].is_file()
    assert "N=1: carried 2.0 %" in f.ours and f"window {100 * n1_on_windows:.1f} %" in f.ours


@pytest.mark.parametrize("k4_least_squares, verdict", [(0.0, "holds"), (0.6, "partly")])
def test_decoding_verdict_compares_each_k_both_ways(tmp_path, k4_least_squares, verdict):
    """Section 3.3.5: the k sweep's models sampled (their own evaluation) against the same models decoded by least
    squares (the decoding job, ``+k`` overrides, no training); the k = 1 finding cites the latter."""
    for i, (k, loss, sampled, lse) in enumerate([(1, 4.0, 0.6, 0.15), (4, 1.0, 0.6, k4_least_squares)]):
        _fake_job(tmp_path / "5.1" / "sweep_k_default", i, {"skill.k": k, "seed": 0}, loss, np.arange(300) < 300 * sampled,
                  wrench={"dt_s": 0.1, "change_rms_force_N": 15.0 / k, "let_go_fraction": 0.1 / k, "let_go_mean_s": 0.2})
        _fake_job(tmp_path / "5.1" / "decoding_default", i, {"+k": k, "seed": 0}, None, np.arange(300) < 300 * lse)
    found = {f.key.split(":")[0]: f for f in check_sweeps(tmp_path, "default")}
    f = found["decoding"]
    assert f.verdict == verdict, f
    assert "k=1: sampled 60.0 %" in f.ours and "least squares 15.0 %" in f.ours and f.figures[0].is_file()
    assert "Decoded by least squares" in found["k_sim"].evidence and "k=1: 15.0 %" in found["k_sim"].evidence
    assert "RMS change per 0.1 s: 1: 15.0 N, 4: 3.8 N." in found["k_sim"].evidence  # no teachers' job here
    assert "Let go, share of live frames (mean spell): 1: 10.0 % (0.20 s), 4: 2.5 % (0.20 s)." in found["k_sim"].evidence


def test_k_sim_cites_how_the_skills_and_their_teachers_push_and_let_go(tmp_path):
    for i, k in enumerate((1, 4)):
        _fake_job(tmp_path / "5.1" / "sweep_k_default", i, {"skill.k": k, "seed": 0}, 1.0, np.arange(100) < 50,
                  wrench={"dt_s": 0.1, "change_rms_force_N": 10.0, "let_go_fraction": 0.05 * k, "let_go_mean_s": 0.25})
    _fake_teachers(tmp_path, "default", np.arange(100) < 70)
    (tmp_path / "5.1" / "teachers_default" / "seed_0" / "results.json").write_text(json.dumps({"wrench": {
        "dt_s": 0.1, "change_rms_force_N": 4.4, "let_go_fraction": 0.102, "let_go_mean_s": 0.57}}))
    f = next(x for x in check_sweeps(tmp_path, "default") if x.key == "k_sim:default")
    assert "1: 10.0 N, 4: 10.0 N; teachers 4.4 N." in f.evidence
    assert "1: 5.0 % (0.25 s), 4: 20.0 % (0.25 s); teachers 10.2 % (0.57 s)." in f.evidence


def test_quality_and_features_verdicts(tmp_path):
    rng = np.random.default_rng(1)
    q = tmp_path / "5.1" / "sweep_quality_default"
    for i, (mask, rate) in enumerate({"q0_q1": 0.5, "q1_q2": 0.6, "q2_q3": 0.4, "q3_inf": 0.1, "train": 0.62}.items()):
        _fake_job(q, i, {"train_mask": mask, "seed": 0}, 1.0, rng.random(300) < rate)
    f = tmp_path / "5.1" / "sweep_features_default"
    for i, (feat, loss, rate) in enumerate([("x", 2.0, 0.5), ("x_dot", 2.1, 0.0), ("x,x_dot", 2.05, 0.6),
                                            ("x,x_dot,f_h", 0.5, 0.7)]):
        _fake_job(f, i, {"skill.features": feat, "seed": 0}, loss, rng.random(300) < rate)
    found = {x.key.split(":")[0]: x for x in check_sweeps(tmp_path, "default")}
    assert found["quality_sim"].verdict == "holds", found["quality_sim"]
    assert "At strength 1.0" not in found["quality_sim"].evidence  # no such evaluation here
    assert found["features_loss"].verdict == "holds", found["features_loss"]
    assert found["features_sim"].verdict == "partly", found["features_sim"]  # x_dot alone never succeeds here


def test_quality_cites_each_quarters_skill_at_strength_1_beside_its_verdict(tmp_path):
    q = tmp_path / "5.1" / "sweep_quality_default"
    for i, (mask, rate, unscaled) in enumerate([("q0_q1", 0.5, 0.3), ("q3_inf", 0.1, 0.0), ("train", 0.6, 0.1)]):
        success = np.arange(100) < 100 * rate
        _fake_job(q, i, {"train_mask": mask, "seed": 0}, 1.0, success,
                  variants={"strength_1": np.arange(100) < 100 * unscaled})
    f = next(x for x in check_sweeps(tmp_path, "default") if x.key == "quality_sim:default")
    assert "quality=q0_q1: 50.0 %" in f.ours and "q0_q1: 30.0" not in f.ours  # the verdict reads the default strength
    assert "At strength 1.0, within 12s: quality=q0_q1: 30.0 %" in f.evidence
    assert "quality=q3_inf: 0.0 %" in f.evidence.split("At strength 1.0")[1]


def _fake_teachers(root: Path, family: str, success: np.ndarray) -> None:
    """A finished ``teachers_<family>`` job whose demonstrators succeed where ``success`` is True."""
    d = root / "5.1" / f"teachers_{family}" / "seed_0"
    d.mkdir(parents=True)
    _rollouts_csv(d / "rollouts.csv", success)
    (d / "results.json").write_text("{}")


@pytest.mark.parametrize("noise_rate, verdict", [(0.7, "holds"), (0.45, "partly"), (0.3, "does not")])
def test_wrench_noise_and_fidelity_verdicts_against_the_teachers(tmp_path, noise_rate, verdict):
    """The fidelity findings compare the skill at strength 1.0 with the teachers' closed-loop success on the
    same starts (the teachers_<family> job), not with the recording's kept demonstrations."""
    rng = np.random.default_rng(2)
    sweep = tmp_path / "5.1" / "sweep_wrench_noise_default"
    for i, (noise, rate) in enumerate({"0.0": 0.3, "1.0": 0.4, "2.0": noise_rate}.items()):
        _fake_job(sweep, i, {"train.wrench_input_noise": noise, "seed": 0}, 1.0, rng.random(300) < 0.9,
                  variants={"strength_1": rng.random(300) < rate})
    _fake_teachers(tmp_path, "default", rng.random(300) < 0.72)
    k = tmp_path / "5.1" / "sweep_k_default"
    _fake_job(k, 0, {"skill.k": 4, "seed": 0}, 1.0, rng.random(300) < 0.9, variants={"strength_1": rng.random(300) < 0.3})
    found = {f.key.split(":")[0]: f for f in check_sweeps(tmp_path, "default")}
    assert found["wrench_noise"].verdict == verdict, found["wrench_noise"]
    assert found["fidelity"].verdict == "does not", found["fidelity"]  # 30 % at strength 1.0 vs the teachers' 72 %


@pytest.mark.parametrize("padded_rate, verdict", [(0.75, "holds"), (0.62, "partly"), (0.45, "does not")])
def test_start_padding_verdict_against_noise_alone_and_the_teachers(tmp_path, padded_rate, verdict):
    rng = np.random.default_rng(3)
    sweep = tmp_path / "5.1" / "sweep_start_padding_hasty"
    for i, (pad, rate) in enumerate({"0": 0.5, "25": padded_rate}.items()):
        _fake_job(sweep, i, {"skill.start_padding": pad, "seed": 0}, 1.0, rng.random(300) < 0.9,
                  variants={"strength_1": rng.random(300) < rate})
    _fake_teachers(tmp_path, "hasty", rng.random(300) < 0.72)
    found = {f.key.split(":")[0]: f for f in check_sweeps(tmp_path, "hasty")}
    assert found["start_padding"].verdict == verdict, found["start_padding"]
    assert "padding=25" in found["start_padding"].ours and "teachers" in found["start_padding"].ours


def test_plan_is_resumable_and_covers_chapter_5(tmp_path):
    import yaml

    sizes = yaml.safe_load((ROOT / "configs" / "reproduce.yaml").read_text())["sizes"]
    jobs = make_plan(sizes["full"], tmp_path)
    names = [j.name for j in jobs]
    assert len(set(names)) == len(names)
    for needed in ("demos_default", "demos_hasty", "analyze_default", "analyze_hasty", "sweep_k_default", "sweep_quality_hasty", "heatmaps", "timing",
                   "fig5_15_waypoints", "fig5_19_compliance", "stability_map", "controller_satellite",
                   "sweep_wrench_noise_hasty", "sweep_start_padding_hasty", "sweep_padding_alone_hasty", "teachers_default",
                   "execution_default", "execution_hasty"):
        assert needed in names
    # full records its training sessions drained, in session order: no second session for Fig. 5.2; reduced, which
    # pins the old recorder, records one beside its training session
    assert not [n for n in names if "drained" in n]
    reduced = [j.name for j in make_plan(sizes["reduced"], tmp_path)]
    assert {"demos_drained_default", "analyze_drained_hasty"} <= set(reduced)
    demos = next(j for j in jobs if j.name == "demos_default")  # done only with its dataset (an archive lacks it)
    (demos.out).mkdir(parents=True)
    (demos.out / "results.json").write_text("{}")
    assert not demos.done
    demos.products[0].parent.mkdir(parents=True, exist_ok=True)
    demos.products[0].write_bytes(b"")
    assert demos.done
    teachers = next(j for j in jobs if j.name == "teachers_default")  # the people as they recorded the demos
    assert f"teachers.experience_from={tmp_path}/data/demos_toy_brick_default.hdf5" in teachers.argv
    decoding = next(j for j in jobs if j.name == "decoding_default")  # after the models it decodes
    assert names.index("decoding_default") == names.index("sweep_k_default") + 1
    assert decoding.needs == ("sweep_k_default",)  # with the sweeps side by side it still waits for them
    assert "eval.mode=mean" in decoding.argv and "+k=1,2,4,8,16,32" in decoding.argv
    assert f"checkpoint={tmp_path}/5.1/sweep_k_default/seed_${{seed}}/k_${{k}}/checkpoint.pt" in decoding.argv
    sweep = next(j for j in jobs if j.name == "sweep_memory_default")
    assert "train.memory=1,5,10,25,50,100" in sweep.argv and "seed=0,2,3" in sweep.command()
    # a model another sweep trained from the same inputs is copied (skill_model/reuse.py): not part of the definition
    assert f"reuse_trained={tmp_path}/5.1" in sweep.argv and not [a for a in sweep.definition() if "reuse" in a]
    assert not sweep.done
    sweep.out.mkdir(parents=True)
    (sweep.out / "sweep.csv").write_text("job\n")
    assert not sweep.done  # gathered, but no job has run
    for memory in (1, 5, 10, 25, 50, 100):  # seed 0 finished, seeds 2 and 3 not yet: only they run
        (sweep.job_dir(0, f"memory_{memory}")).mkdir(parents=True)
        (sweep.job_dir(0, f"memory_{memory}") / "results.json").write_text('{"success_rate": 0.5}')
    assert not sweep.done and "seed=2,3" in sweep.command()
    for seed in (2, 3):
        for memory in (1, 5, 10, 25, 50, 100):
            sweep.job_dir(seed, f"memory_{memory}").mkdir(parents=True)
            (sweep.job_dir(seed, f"memory_{memory}") / "results.json").write_text('{"success_rate": 0.5}')
    assert sweep.done  # a relaunch skips it
    # its models once more on their training windows, on the same starts (no variants: the verdict reads these)
    windows = next(j for j in jobs if j.name == "windows_default")
    assert names.index("windows_default") == names.index("sweep_memory_default") + 1
    assert "eval.window=trained" in windows.argv and "+memory=1,5,10,25,50,100" in windows.argv
    assert f"checkpoint={sweep.out}/seed_${{seed}}/memory_${{memory}}/checkpoint.pt" in windows.argv
    assert not [a for a in windows.argv if a.startswith("eval.variants")] and windows.leaves[0] == "memory_1"
    # Fig. 5.5's loss on shared pivots reads every model of the sweep's seeds and memories, after all multiruns
    shared = next(j for j in jobs if j.name == "memory_loss_default")
    assert f"sweep_dir={sweep.out}" in shared.argv and "seeds=[0,2,3]" in shared.argv
    assert "memories=[1,5,10,25,50,100]" in shared.argv and shared.needs == ("sweep_memory_default",)
    by_name = {j.name: j for j in jobs}  # every job that reads another's files names it
    assert by_name["windows_default"].needs == ("sweep_memory_default",)
    assert by_name["teachers_hasty"].needs == ("demos_hasty",) == by_name["sweep_k_units_hasty"].needs
    assert set(by_name["loss_split_hasty"].needs) == {f"sweep_{n}_hasty" for n in ("k", "memory", "features",
                                                                                   "quality", "baselines")}
    seeded = [i for i, j in enumerate(jobs) if isinstance(j, SeededMultirun)]
    assert seeded == list(range(seeded[0], seeded[-1] + 1)) and names.index("memory_loss_default") > seeded[-1]
    (sweep.out / "sweep.csv").unlink()  # every model there, the gather lost: only the gather runs again
    assert not sweep.done and [c[1] for c in sweep.commands(12.0)] == ["scripts/plot_sweep.py"]


def test_findings_name_the_plans_jobs_and_wait_for_them(tmp_path):
    """Every job a finding reads is one of the plan's, and a finding whose sweep is unfinished says "not run"
    without numbers or figures rather than a verdict on part of the seeds."""
    import yaml

    sizes = yaml.safe_load((ROOT / "configs" / "reproduce.yaml").read_text())["sizes"]
    for size in ("reduced", "full"):
        names = {j.name for j in make_plan(sizes[size], tmp_path)}
        families = sizes[size]["sweep_families"]
        found = all_findings(tmp_path, families, training_drained=training_session_drained(sizes[size]["record"]),
                             sweeps={family: sweep_names(sizes[size], family) for family in families})
        for f in found:
            assert f.jobs and set(f.jobs) <= names, (size, f)
        # the k sweep at k = 4's units: at the full size only where the larger k assemble worse (hasty)
        assert [f.key for f in found if f.key.startswith("k_units")] == (["k_units:hasty"] if size == "full" else [])
    assert [n for n in names if n.startswith("sweep_k_units")] == ["sweep_k_units_hasty"]
    q = tmp_path / "5.1" / "sweep_quality_default"
    for i, mask in enumerate(("q1_q2", "q3_inf", "train")):
        _fake_job(q, i, {"train_mask": mask, "seed": 0}, 1.0, np.arange(300) < 100 * (i + 1))
    finished = {f.key: f for f in all_findings(tmp_path, ["default"])}
    waiting = {f.key: f for f in all_findings(tmp_path, ["default"], unfinished={"sweep_quality_default"})}
    assert finished["quality_sim:default"].verdict == "partly" and finished["quality_sim:default"].figures
    f = waiting["quality_sim:default"]
    assert (f.verdict, f.ours, f.figures) == ("not run", "—", []) and "sweep_quality_default not finished" in f.evidence
    assert waiting["k_loss:default"] == finished["k_loss:default"]  # the others are left alone


@pytest.mark.parametrize("padding_alone, verdict", [(0.3, "holds"), (0.75, "partly")])
def test_padding_with_noise_is_the_two_by_two(tmp_path, padding_alone, verdict):
    """Both levers above each alone: holds; padding alone as good as both: only partly."""
    rng = np.random.default_rng(2)
    cells = [("wrench_noise", "train.wrench_input_noise", v, r) for v, r in (("0.0", 0.1), ("2.0", 0.3))] + [
        ("start_padding", "skill.start_padding", "25", 0.75), ("padding_alone", "skill.start_padding", "25", padding_alone)]
    for i, (sweep, key, value, rate) in enumerate(cells):
        _fake_job(tmp_path / "5.1" / f"sweep_{sweep}_default", i, {key: value, "seed": 0}, 1.0, rng.random(300) < 0.9,
                  variants={"strength_1": rng.random(300) < rate})
    found = {f.key.split(":")[0]: f for f in check_sweeps(tmp_path, "default")}
    f = found["padding_with_noise"]
    assert f.verdict == verdict, f
    assert "neither" in f.ours and "padding alone" in f.ours and f.figures[0].is_file()


@pytest.mark.parametrize("held_rate, verdict", [(0.55, "holds"), (0.42, "partly"), (0.3, "does not")])
def test_k_units_verdict_sets_each_larger_k_at_k4s_units_against_its_budget_and_k4(tmp_path, held_rate, verdict):
    """k = 16 at k = 4's units above k = 16 at its budget (intervals apart) and as good as k = 4: holds; above its
    budget but short of k = 4: partly; neither: does not."""
    rng = np.random.default_rng(3)
    for i, (k, rate, units) in enumerate(((4, 0.55, 45), (16, 0.3, 32))):
        _fake_job(tmp_path / "5.1" / "sweep_k_default", i, {"skill.k": k, "seed": 0}, 1.0, rng.random(500) < rate,
                  units=units)
    for i, (k, rate) in enumerate(((4, 0.55), (16, held_rate))):
        _fake_job(tmp_path / "5.1" / "sweep_k_units_default", i, {"skill.k": k, "seed": 0}, 1.0,
                  rng.random(500) < rate, units=45)
    f = {f.key: f for f in check_sweeps(tmp_path, "default", sweeps=["k", "k_units"])}["k_units:default"]
    assert f.verdict == verdict, f
    assert "k=16: 45 units" in f.ours and "at its budget (32 units)" in f.ours and "k=4 (45 units)" in f.ours
    assert [f.key for f in check_sweeps(tmp_path, "default", sweeps=["k"])].count("k_units:default") == 0


@pytest.mark.parametrize("bimodal, verdict", [(0.20, "holds"), (0.05, "does not")])
def test_modes_verdict_reads_the_share_against_the_false_positives(tmp_path, bimodal, verdict):
    d = tmp_path / "data" / "analysis_default"
    d.mkdir(parents=True)
    (d / "results.json").write_text(json.dumps({"force_modes": {
        "queries": 400, "neighbours": 40, "bimodal_fraction": bimodal, "null_fraction": 0.03, "median_separation": 3.5,
        "by_axis": {"f_x": 0.01, "t_x": bimodal, "t_z": bimodal / 2},
        "by_distance": {"edges_mm": [0.0, 5.0, 1e9], "bimodal_fraction": [bimodal, bimodal], "queries": [200, 200]}}}))
    f = check_modes(tmp_path, "default")
    assert f.verdict == verdict and "surrogate: 3.0 %" in f.ours and "> 5 mm" in f.ours
    assert f"most often along t_x ({100 * bimodal:.0f} %), t_z" in f.ours


@pytest.mark.parametrize("median, rho_ci, verdicts", [(14.5, [-0.3, -0.1], ("holds", "holds")),
                                                     (7.7, [-0.1, 0.05], ("does not", "does not"))])
def test_dataset_and_learning_effect_verdicts(tmp_path, median, rho_ci, verdicts):
    """Fig. 5.1: the training demos' median near the thesis' 18 s; Fig. 5.2: on the drained session, durations
    fall over the recording order (ρ's interval below 0) — whatever the cut-off training dataset shows."""
    def analysis(name: str, median: float, rho_ci: list[float]) -> None:
        d = tmp_path / "data" / name
        d.mkdir(parents=True)
        (d / "results.json").write_text(json.dumps({
            "demos": 900, "total_duration_s": 14452.7, "duration_s": {"median": median},
            "duration_quartiles_s": [10.9, median, 19.5],
            "masks": {"q0_q1": 225, "q1_q2": 225, "q2_q3": 225, "q3_inf": 225, "valid": 100},
            "duration_trend": {"spearman_rho": sum(rho_ci) / 2, "spearman_rho_ci": rho_ci, "first_quarter_mean_s": 18.7,
                               "last_quarter_mean_s": 12.0}}))

    analysis("analysis_default", median, [-0.45, -0.25])  # cut off at its target: always a strong "trend"
    analysis("analysis_drained_default", median + 4.0, rho_ci)
    found = {f.key.split(":")[0]: f for f in all_findings(tmp_path, ["default"])}
    assert (found["dataset"].verdict, found["learning"].verdict) == verdicts
    assert f"median {median:.1f} s" in found["dataset"].ours and "quarters of 225/225/225/225" in found["dataset"].ours
    assert f"drained: median {median + 4.0:.1f} s" in found["dataset"].ours
    assert f"[{rho_ci[0]:.2f}, {rho_ci[1]:.2f}]" in found["learning"].ours and "[-0.45, -0.25]" in found["learning"].evidence
    # a training session drained in session order is Fig. 5.2's session itself (the other folder is not read)
    trained = {f.key.split(":")[0]: f for f in all_findings(tmp_path, ["default"], training_drained=True)}
    assert trained["learning"].verdict == "holds" and "[-0.45, -0.25]" in trained["learning"].ours
    assert trained["learning"].jobs == ("analyze_default",) and "drained: median" not in trained["dataset"].ours


@pytest.mark.parametrize("plateaus, verdict", [([(11.2, 3.0), (5.1, 1.5)], "holds"), ([(20.3, 3.0)], "partly")])
def test_execution_verdict_reads_the_plateaus_off_the_curves(tmp_path, plateaus, verdict):
    """Fig. 5.3: the fixed-start rollouts' goal-distance curves rest where the part jams; the thesis' plateaus are
    slightly over 10 mm and around 5 mm."""
    from skill_model.plateaus import write_distance_curves
    from test_plateaus import _curve

    for i, seed in enumerate((0, 2)):
        _fake_job(tmp_path / "5.1" / "execution_default", i, {"seed": seed}, None, np.arange(30) < 20)
        curves = np.stack([_curve(plateaus) for _ in range(30)], axis=1)
        write_distance_curves(tmp_path / "5.1" / "execution_default" / f"seed_{seed}" / str(i) / "distance_curve.csv",
                              curves, 0.1)
    f = {f.key: f for f in all_findings(tmp_path, ["default"])}["execution:default"]
    assert f.verdict == verdict, f
    assert "66.7 %" in f.ours and "60 rollouts, 2 seeds" in f.ours and f.figures[0].name == "stalls.png"
    # 15 mm at 5 mm/s to 20 mm, and any rest farther out before it
    assert f"median first passage 20mm {3.0 + sum(s for mm, s in plateaus if mm > 20):.1f} s" in f.ours


def test_teachers_are_pooled_over_the_seeds_starts(tmp_path):
    """The demonstrators run on every training seed's starts; their interval spans the seeds' spread."""
    for seed, rate in ((0, 0.2), (2, 0.8)):
        d = tmp_path / "5.1" / "teachers_default" / f"seed_{seed}"
        d.mkdir(parents=True)
        _rollouts_csv(d / "rollouts.csv", np.arange(200) < 200 * rate)
    rates = teachers_rates(tmp_path, "default")
    assert rates["20s"].value == pytest.approx(0.5) and rates["20s"].seeds == 2
    assert rates["20s"].low < 0.3 and rates["20s"].high > 0.7


def test_controller_time_limits_one_for_all_or_per_controller(tmp_path):
    import yaml

    sizes = yaml.safe_load((ROOT / "configs" / "reproduce.yaml").read_text())["sizes"]

    def limits(size):
        return {j.name: next(a for a in j.argv if a.startswith("time_limit=")) for j in make_plan(size, tmp_path)
                if j.name.startswith("controller_")}

    assert limits(sizes["reduced"]) == {"controller_toy_brick": "time_limit=20.0",
                                        "controller_satellite": "time_limit=60.0"}
    assert set(limits(sizes["full"]).values()) == {"time_limit=60.0"}
    with pytest.raises(ValueError, match="no limit for the 'satellite' controller"):
        make_plan({**sizes["reduced"], "controller": {"trials": 2, "batch": 2, "time_limit": {"toy_brick": 20.0}}},
                  tmp_path)


def _reproduce(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce.py"), *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=1500)


def _smoke_jobs() -> int:
    import yaml

    return len(make_plan(yaml.safe_load((ROOT / "configs" / "reproduce.yaml").read_text())["sizes"]["smoke"], Path("/x")))


@pytest.mark.long
def test_reproduce_smoke_runs_everything_and_reports_every_finding(tmp_path):
    out, archive = tmp_path / "smoke", tmp_path / "archive"
    proc = _reproduce([f"hydra.run.dir={out}", "progress=false", f"+sizes.smoke.archive={archive}"], tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["failed"] == []
    findings = json.loads((out / "findings.json").read_text())
    assert summary["findings"] == len(findings) >= 20
    assert not [f["key"] for f in findings if f["verdict"] == "not run"]  # every job left its files
    page = (out / "results.md").read_text()
    assert "size **smoke**" in page and page.count("| **") == len(findings)
    again = _reproduce([f"hydra.run.dir={out}", "progress=false"], tmp_path)  # resumes: nothing left to run
    statuses = re.findall(r"^\S+\s+(done|ran|failed)\s+\d+ s", again.stdout, re.M)  # one line per job
    assert again.returncode == 0 and len(statuses) == _smoke_jobs() and set(statuses) == {"done"}, again.stdout[-2000:]
    docs = tmp_path / "docs"  # only=[]: no job at all, the size's page from what is there
    page_only = _reproduce([f"hydra.run.dir={out}", "progress=false", "only=[]", f"docs={docs}"], tmp_path)
    assert page_only.returncode == 0, page_only.stdout[-2000:] + page_only.stderr[-2000:]
    statuses = re.findall(r"^\S+\s+(done|ran|failed|pending)\s+\d+ s", page_only.stdout, re.M)
    assert len(statuses) == _smoke_jobs() and set(statuses) == {"done"}, page_only.stdout[-2000:]
    docs_page = (docs / "results_smoke.md").read_text()
    assert docs_page.count("| **") == len(findings) and "(figures/results_smoke/" in docs_page
    assert list((docs / "figures" / "results_smoke").glob("*.png"))
    # another machine: a fresh folder restored from the archive gives the same page; only the recording, whose
    # dataset is not archived, is left to run
    fresh = tmp_path / "fresh"
    restored = _reproduce([f"hydra.run.dir={fresh}", "progress=false", "only=[]", f"+sizes.smoke.archive={archive}"],
                          tmp_path)
    assert restored.returncode == 0, restored.stdout[-2000:] + restored.stderr[-2000:]
    statuses = dict(re.findall(r"^(\S+)\s+(done|ran|failed|pending)\s+\d+ s", restored.stdout, re.M))
    assert {n for n, s in statuses.items() if s != "done"} == {"demos_default"}, restored.stdout[-2000:]
    again = json.loads((fresh / "findings.json").read_text())
    assert [(f["key"], f["verdict"], f["ours"]) for f in again] == [(f["key"], f["verdict"], f["ours"]) for f in findings]


@pytest.mark.long
def test_only_none_writes_the_page_of_an_unrun_size_with_every_job_pending(tmp_path):
    """only=[] starts no job: every job of the plan is listed as pending and every finding as not run."""
    out, docs = tmp_path / "empty", tmp_path / "docs"
    proc = _reproduce([f"hydra.run.dir={out}", "progress=false", "only=[]", f"docs={docs}"], tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    statuses = re.findall(r"^\S+\s+(done|ran|failed|pending)\s+\d+ s", proc.stdout, re.M)
    assert len(statuses) == _smoke_jobs() and set(statuses) == {"pending"}
    assert not (out / "data").exists()  # nothing ran
    page = (docs / "results_smoke.md").read_text()
    findings = json.loads((out / "findings.json").read_text())
    assert {f["verdict"] for f in findings} == {"not run"} and page.count("| **not run** |") == len(findings)
    assert page.count("| pending |") == _smoke_jobs()


@pytest.mark.long
def test_sweep_runs_on_the_submitit_local_launcher(tmp_path):
    """The cluster path: the same sweep through hydra-submitit-launcher's local executor."""
    out = tmp_path / "sub"  # hydra-submitit-launcher is in the [dev] extra: a missing plugin fails, not skips
    proc = _reproduce([f"hydra.run.dir={out}", "progress=false", "launcher=submitit_local", "only=[demos_default,sweep_k_default]"],
                      tmp_path)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    jobs = sorted(str(p.parent.relative_to(out / "5.1" / "sweep_k_default"))
                  for p in (out / "5.1" / "sweep_k_default").rglob("results.json"))
    assert jobs == ["seed_0/k_1", "seed_0/k_16", "seed_0/k_4"]
    assert list((out / "5.1" / "sweep_k_default").rglob("*submitit*")) or list((out / "5.1" / "sweep_k_default").rglob("*.pkl"))


def test_a_jobs_record_keeps_every_run(tmp_path):
    """A sweep that gains seeds runs twice: the report's wall time is both runs', with both commits."""
    from reproduction.plan import Job
    from reproduction.runner import RECORD_FILE, Outcome, _record_run

    job = Job("sweep_k_default", "5.1", "Fig. 5.4", ("x",), tmp_path)
    (tmp_path / RECORD_FILE).write_text(json.dumps({"commit": "aaa", "wall_s": 100.0}))  # before "runs" existed
    _record_run(tmp_path / RECORD_FILE, "bbb", 50.04)
    record = Outcome(job, "ran", 50.0, tmp_path / "log").record
    assert record["wall_s"] == 150.0 and record["commit"] == "bbb"
    assert record["runs"] == [{"commit": "aaa", "wall_s": 100.0}, {"commit": "bbb", "wall_s": 50.0}]


def test_model_time_is_read_from_the_models_files_and_survives_a_killed_run(tmp_path):
    """The job table's model time sums training, evaluation and variants of the models there, whether or not
    the run that made them finished; models done counts them against the sweep's seeds x values."""
    from reproduction.plan import SeededMultirun
    from reproduction.report import write_report
    from reproduction.runner import Outcome

    sweep = SeededMultirun("sweep_k_default", "5.1", "Fig. 5.4", ("x",), tmp_path / "k", seeds=(0, 2), leaves=("k_1", "k_4"))
    for leaf, train_s in (("k_1", 100.0), ("k_4", 300.0)):  # seed 0 done, seed 2 killed before its models
        sweep.job_dir(0, leaf).mkdir(parents=True)
        (sweep.job_dir(0, leaf) / "results.json").write_text(json.dumps(
            {"success_rate": 0.5, "train": {"wall_s": train_s}, "wall_s": 20.0, "variants": {"fixed": {"wall_s": 5.0}}}))
    assert sweep.model_seconds() == [125.0, 325.0]
    (sweep.job_dir(0, "k_4") / "results.json").write_text(json.dumps(  # copied from another sweep: evaluated only
        {"success_rate": 0.5, "train": {"wall_s": 300.0, "reused_from": "sweep_x/seed_0/x_4"}, "wall_s": 20.0}))
    assert sweep.model_seconds() == [125.0, 20.0]
    (sweep.job_dir(0, "k_4") / "results.json").write_text(json.dumps(  # and its evaluation with it: no time
        {"success_rate": 0.5, "train": {"wall_s": 300.0, "reused_from": "sweep_x/seed_0/x_4"}, "wall_s": 20.0,
         "variants": {"fixed": {"wall_s": 5.0}}, "evaluation_reused_from": "sweep_x/seed_0/x_4"}))
    assert sweep.model_seconds() == [125.0, 0.0]
    (sweep.job_dir(0, "k_4") / "results.json").write_text(json.dumps(
        {"success_rate": 0.5, "train": {"wall_s": 300.0}, "wall_s": 20.0, "variants": {"fixed": {"wall_s": 5.0}}}))
    page = write_report([], [Outcome(sweep, "pending", 0.0, tmp_path / "log")], tmp_path / "r.md", "full", {}, "cmd")
    assert "| sweep_k_default | 5.1 | pending | 2 / 4 | — | 450, 325 | — |" in page.read_text()


def test_the_pages_figure_folder_holds_only_its_figures(tmp_path):
    """A finding withheld on the next page takes its copied figure with it."""
    from PIL import Image

    from reproduction.findings import Finding, withhold_unfinished
    from reproduction.report import write_report

    png = tmp_path / "summary.png"
    Image.new("RGB", (20, 10)).save(png)
    f = Finding("quality_sim:default", "5.1.6", "Fig. 5.7", "thesis", "ours", "holds", figures=[png],
                jobs=("sweep_quality_default",))
    figures = tmp_path / "figures"
    write_report([f], [], tmp_path / "r.md", "full", {}, "cmd", figures_dir=figures)
    assert [p.name for p in figures.glob("*.png")] == ["quality_sim_default_summary.png"]
    write_report([withhold_unfinished(f, {"sweep_quality_default"})], [], tmp_path / "r.md", "full", {}, "cmd",
                 figures_dir=figures)
    assert not list(figures.glob("*.png")) and "![" not in (tmp_path / "r.md").read_text()


_RENDEZVOUS = """
import json, pathlib, sys, time
out, result, needs_done, wait_for, ok, timeout_s = pathlib.Path(sys.argv[1]), *json.loads(sys.argv[2])
out.mkdir(parents=True, exist_ok=True)
(out / "started").write_text("1")
if not all(pathlib.Path(p).is_file() for p in needs_done):
    sys.exit(4)
t_end = time.monotonic() + timeout_s
while not all(pathlib.Path(p).is_file() for p in wait_for):
    if time.monotonic() > t_end:
        sys.exit(5)
    time.sleep(0.02)
if not ok:
    sys.exit(3)
result = out / result
result.parent.mkdir(parents=True, exist_ok=True)
result.write_text(json.dumps(dict(success_rate=0.5)))
"""


def _rendezvous_job(out: Path, wait_for: list[Path], needs_done: list[Path] = (), ok: bool = True,
                    timeout_s: float = 60.0, result: str = "seed_0/results.json") -> tuple[str, ...]:
    """A job's python arguments: it marks ``out/started``, fails unless every ``needs_done`` file is there,
    waits (at most ``timeout_s``) until every ``wait_for`` file appears — which only happens if the jobs that
    write them run at the same time — then writes ``out/result`` (or exits 3 when not ``ok``). Causality through
    files, no clocks: run one after another, a waiting job times out and fails."""
    spec = [result, [str(p) for p in needs_done], [str(p) for p in wait_for], ok, timeout_s]
    return ("-c", _RENDEZVOUS, str(out), json.dumps(spec))


def test_sweeps_run_side_by_side_when_asked_and_keep_their_order(tmp_path):
    """parallel_sweeps > 1 (a cluster launcher): consecutive seeded multiruns at once; other jobs one by one.
    Each sweep finishes only once all four have started, so one after another they would fail."""
    from reproduction.plan import Job, SeededMultirun
    from reproduction.runner import run_jobs

    started = [tmp_path / f"s{i}" / "started" for i in range(4)]
    first = Job("first", "data", "-", _rendezvous_job(tmp_path / "a", [], result="results.json"), tmp_path / "a")
    sweeps = [SeededMultirun(f"sweep_{i}", "5.1", "-", _rendezvous_job(tmp_path / f"s{i}", started), tmp_path / f"s{i}",
                             seeds=(0,)) for i in range(4)]
    outcomes = run_jobs([first, *sweeps], tmp_path / "logs", limit_s=1.0, progress=False, parallel_sweeps=4)
    assert [o.job.name for o in outcomes] == ["first", "sweep_0", "sweep_1", "sweep_2", "sweep_3"]
    assert {o.status for o in outcomes} == {"ran"}  # the four sweeps overlapped
    # the control: one at a time, the same rendezvous cannot be met (a short wait, so that this fails fast)
    alone = [SeededMultirun(f"alone_{i}", "5.1", "-", _rendezvous_job(tmp_path / f"t{i}", [tmp_path / f"t{j}" / "started" for j in range(2)],
                                                                      timeout_s=1.0), tmp_path / f"t{i}", seeds=(0,))
             for i in range(2)]
    assert [o.status for o in run_jobs(alone, tmp_path / "logs", limit_s=1.0, progress=False)] == ["failed", "ran"]
    with pytest.raises(ValueError, match="at least 1"):
        run_jobs([first], tmp_path / "logs", limit_s=1.0, progress=False, parallel_sweeps=0)


def test_a_job_starts_after_the_jobs_it_needs_also_side_by_side_and_not_after_a_failed_one(tmp_path):
    """With the sweeps side by side (a cluster), a job reading a sweep's models (the decoding job) waits for that
    sweep and no other; one whose sweep failed is not run, and says why. A need after its job is refused.
    No clocks: decoding fails unless sweep_k's result is there when it starts; sweep_k finishes only once
    sweep_quality has started, so the two sweeps must overlap."""
    from reproduction.plan import Job, SeededMultirun, check_needs
    from reproduction.runner import run_jobs

    def job(name: str, wait_for=(), needs_done=(), needs: tuple[str, ...] = (), ok: bool = True) -> SeededMultirun:
        return SeededMultirun(name, "5.1", "-", _rendezvous_job(tmp_path / name, list(wait_for), list(needs_done), ok),
                              tmp_path / name, seeds=(0,), needs=needs)

    jobs = [job("sweep_k", wait_for=[tmp_path / "sweep_quality" / "started"]), job("sweep_memory", ok=False),
            job("sweep_quality"),
            job("decoding", needs_done=[tmp_path / "sweep_k" / "seed_0" / "results.json"], needs=("sweep_k",)),
            job("windows", needs=("sweep_memory",))]
    outcomes = run_jobs(jobs, tmp_path / "logs", limit_s=1.0, progress=False, parallel_sweeps=4)
    assert [(o.job.name, o.status) for o in outcomes] == [
        ("sweep_k", "ran"), ("sweep_memory", "failed"), ("sweep_quality", "ran"), ("decoding", "ran"),
        ("windows", "failed")]
    assert not (tmp_path / "windows").exists()
    assert "sweep_memory, which failed" in (tmp_path / "logs" / "windows.log").read_text()
    # a need that is not in this run (only=...) is taken as done; one after its job would wait for ever
    assert [o.status for o in run_jobs([jobs[3]], tmp_path / "logs", 1.0, progress=False)] == ["done"]
    with pytest.raises(ValueError, match="decoding needs \\['sweep_k'\\]"):
        run_jobs([jobs[3], jobs[0]], tmp_path / "logs", 1.0, progress=False)
    with pytest.raises(ValueError, match="needs"):
        check_needs([Job("a", "data", "-", ("x",), tmp_path / "a", needs=("a",))])


def test_the_pages_time_in_all_adds_the_model_time_and_takes_the_longest_chain_on_a_cluster(tmp_path):
    """Here: the other jobs' wall time plus the model time over the workers; on a cluster the sum of each
    multirun's longest model, or with the sweeps side by side the longest chain of a job and its needs."""
    from reproduction.plan import Job, SeededMultirun
    from reproduction.report import time_summary
    from reproduction.runner import RECORD_FILE, Outcome, _record_run

    def sweep(name: str, seconds: list[float], needs: tuple[str, ...] = ()) -> SeededMultirun:
        job = SeededMultirun(name, "5.1", "-", ("x",), tmp_path / name, seeds=(0,),
                             leaves=tuple(f"m{i}" for i in range(len(seconds))), needs=needs)
        for i, s in enumerate(seconds):
            job.job_dir(0, f"m{i}").mkdir(parents=True)
            (job.job_dir(0, f"m{i}") / "results.json").write_text(json.dumps(
                {"success_rate": 0.5, "train": {"wall_s": s - 600.0}, "wall_s": 600.0}))
        return job

    data = Job("demos", "data", "-", ("x",), tmp_path / "demos")
    data.out.mkdir()
    _record_run(data.out / RECORD_FILE, "aaa", 1800.0)
    jobs = [data, sweep("sweep_k", [3600.0, 7200.0], ("demos",)), sweep("decoding", [1800.0], ("sweep_k",)),
            sweep("sweep_memory", [3600.0, 5400.0], ("demos",)),
            Job("loss_split", "5.1", "-", ("x",), tmp_path / "ls", needs=("sweep_k", "sweep_memory"))]
    text = time_summary([Outcome(j, "done", 0.0, tmp_path / "log") for j in jobs], workers=2)
    # 6 h of model time, 0.5 h of other jobs (one not run yet): here 0.5 + 6 / 2; one after another 0.5 + 2 +
    # 0.5 + 1.5; side by side 0.5 + the k sweep and its decoding, 2.5 (the memory sweep takes 1.5)
    assert "6.0 h of model time" in text and "0.5 h of wall time in the other jobs (1 of them not run yet)" in text
    assert "here: ≈ 3.5 h" in text and "≈ 4.5 h with the sweeps one after another" in text
    assert "≈ 3.0 h side by side" in text


def test_code_version_is_dirty_for_code_but_not_for_the_results_archive(tmp_path):
    from reproduction.version import code_version

    def git(*args):
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path, check=True,
                       capture_output=True)

    git("init", "-q")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "job.json").write_text("{}")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", ".")
    git("commit", "-qm", "init")
    clean = code_version(tmp_path)
    assert clean and not clean.endswith("+dirty") and clean != "unknown"
    (tmp_path / "results" / "job.json").write_text('{"more": 1}')  # the archive growing while a size runs
    (tmp_path / "results" / "new.json").write_text("{}")
    assert code_version(tmp_path) == clean
    (tmp_path / "code.py").write_text("x = 2\n")
    assert code_version(tmp_path) == clean + "+dirty"
