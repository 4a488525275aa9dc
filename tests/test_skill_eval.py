"""skill_model.evaluation (closed-loop rollouts), scripts/eval_skill.py and a sweep smoke run with plot_sweep."""

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from skill_model.evaluation import THESIS_FIXED_STARTS, evaluate, fixed_start, heldout_starts
from warp_assembly.demos import dataset
from warp_assembly.tasks.library import make_task

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


class ConstantPush:
    """A trivial policy: a constant force along z per world (N), ignoring the state."""

    def __init__(self, forces):
        self.forces = torch.tensor(forces, dtype=torch.float32)
        self.num_worlds = len(forces)
        self.resets = 0

    def reset(self, mask=None):
        self.resets += 1

    def act(self, x, x_dot, f_h_prev):
        assert x.shape == (self.num_worlds, 7) and x_dot.shape == (self.num_worlds, 6)
        f = torch.zeros(self.num_worlds, 6)
        f[:, 2] = self.forces
        return f


@pytest.fixture(scope="module")
def peg():
    return make_task("peg_in_hole")


def test_push_down_succeeds_push_up_fails_with_both_limits(peg):
    starts = fixed_start(peg).expand(3, 7)  # aligned, 22 mm above the goal
    down = evaluate(ConstantPush([-60.0, -60.0]), peg, starts, (0.5, 1.0), record_worlds=2, clip_wrench=False)
    # 22 mm at the free-flight speed f / d_lin = 30 mm/s: about 0.73 s, so 1 s suffices and 0.5 s does not
    assert down.rollouts == 3 and down.final_distance[1.0].shape == (3,)
    assert np.all((down.time_to_success > 0.6) & (down.time_to_success < 0.85))
    assert down.success(1.0).all() and not down.success(0.5).any()
    assert np.all(down.final_distance[1.0] <= 5e-4) and np.all(down.final_distance[0.5] > 5e-3)
    assert not down.unstable.any()
    # the result is frozen at success: the curve ends at the distance recorded at the success frame
    np.testing.assert_allclose(down.distance_curve[-1], down.final_distance[1.0])
    assert down.distance_curve.shape == (11, 3) and down.trajectory.shape == (101, 2, 7)
    # parked at success: the pose stays where it succeeded (no more simulation), reported ok, not unstable
    first = int(round(down.time_to_success[0] / down.frame_dt))
    np.testing.assert_array_equal(down.trajectory[first:], np.broadcast_to(down.trajectory[first], down.trajectory[first:].shape))
    assert not np.array_equal(down.trajectory[first - 1], down.trajectory[first])  # it moved until then
    assert (down.status == 0).all()
    np.testing.assert_allclose(down.trajectory[0], starts[:2].numpy(), atol=1e-6)
    # the padded last batch (one real start) gives what the full batch gave
    np.testing.assert_allclose(down.time_to_success, down.time_to_success[0])
    s = down.summary(1.0)
    assert s["success_rate"] == 1.0 and s["unstable"] == 0 and s["final_distance_mm"]["max"] <= 0.5
    assert len(down.rows()) == 3 and down.rows()[0]["success_1s"] is True

    up = evaluate(ConstantPush([60.0]), peg, starts[:1], 1.0, clip_wrench=False)
    # clipped to the task's 34 N force limit the same push is slower: 22 mm at 17 mm/s, about 1.3 s
    slow = evaluate(ConstantPush([-60.0]), peg, starts[:1], 2.0)
    assert 1.15 < slow.time_to_success[0] < 1.5
    assert not up.success(1.0).any() and np.isinf(up.time_to_success).all()
    assert up.final_distance[1.0][0] > 0.022 + 0.02  # moved away from the goal
    assert up.summary(1.0)["median_time_s"] is None


class Flip:
    """f_z = ±a, flipping sign every ``period`` frames (an exact square wave for the wrench statistics)."""

    def __init__(self, a: float, period: int):
        self.a, self.period, self.num_worlds, self.frame = a, period, 1, 0

    def reset(self, mask=None):
        self.frame = 0

    def act(self, x, x_dot, f_h_prev):
        f = torch.zeros(1, 6)
        f[0, 2] = self.a if (self.frame // self.period) % 2 == 0 else -self.a
        self.frame += 1
        return f


def test_wrench_statistics_measure_size_and_change_over_the_live_frames(peg):
    starts = fixed_start(peg).expand(1, 7)
    # a constant push: RMS its size, no change; the frames after success (f_h = 0) do not count
    push = evaluate(ConstantPush([-20.0]), peg, starts, 3.0).wrench
    assert 100 < push.frames[0] < 300  # about 1.3 s at 100 Hz, not the 3 s limit
    stats = push.summary()
    assert stats["rms"] == pytest.approx([0, 0, 20, 0, 0, 0], abs=1e-4) and stats["change_rms"] == pytest.approx([0] * 6)
    assert stats["rms_force_N"] == pytest.approx(20.0) and stats["change_rms_torque_Nm"] == 0.0
    assert stats["clipped_fraction"] == 0.0  # within the 34 N bound
    over = evaluate(ConstantPush([-60.0]), peg, starts, 3.0).wrench.summary()
    assert over["clipped_fraction"] == 1.0 and over["rms_force_N"] == pytest.approx(peg.force_limit)
    # a square wave flipping every 0.1 s (the curve instants): every change is 2 a
    flip = evaluate(Flip(5.0, 10), peg, starts, 1.0).wrench.summary()
    assert flip["dt_s"] == pytest.approx(0.1) and flip["rms_force_N"] == pytest.approx(5.0)
    assert flip["change_rms"][2] == pytest.approx(10.0) and flip["change_rms_force_N"] == pytest.approx(10.0)
    # flipping every 0.2 s: of the 9 changes counted in 1 s (the first, the ramp from rest, is not), 4 are 2 a
    slow = evaluate(Flip(5.0, 20), peg, starts, 1.0).wrench
    assert slow.changes[0] == 9 and slow.summary()["change_rms_force_N"] == pytest.approx(10 * (4 / 9) ** 0.5)
    assert stats["let_go_fraction"] == 0.0 and stats["let_go_mean_s"] is None  # a pushing hand never lets go


class LetGo(Flip):
    """f_z = a for ``period`` frames, then let go (f_h = 0) for ``period`` frames, and again."""

    def act(self, x, x_dot, f_h_prev):
        f = super().act(x, x_dot, f_h_prev)
        return f.clamp_min(0.0)


def test_let_go_statistics_count_the_frames_and_spells_with_the_hand_off_the_device(peg):
    starts = fixed_start(peg).expand(1, 7)
    # pushing up (away from the goal) 0.2 s, off 0.2 s, for 2 s: half the frames let go, in 5 spells of 0.2 s
    stats = evaluate(LetGo(5.0, 20), peg, starts, 2.0).wrench
    assert stats.frames[0] == 200 and stats.let_go[0] == 100 and stats.let_go_spells[0] == 5
    summary = stats.summary()
    assert summary["let_go_fraction"] == pytest.approx(0.5) and summary["let_go_mean_s"] == pytest.approx(0.2)
    # a tiny push is not a push: below 1 % of the bounds it counts as let go
    tiny = evaluate(ConstantPush([0.005 * peg.force_limit]), peg, starts, 1.0).wrench.summary()
    assert tiny["let_go_fraction"] == 1.0 and tiny["let_go_mean_s"] == pytest.approx(1.0)


def test_unstable_worlds_are_failures_reported_separately(peg):
    starts = fixed_start(peg).expand(2, 7)
    r = evaluate(ConstantPush([-1.0e4, -60.0]), peg, starts, 1.0, clip_wrench=False)
    assert r.unstable.tolist() == [True, False]
    assert r.success(1.0).tolist() == [False, True]
    assert r.status[0] != 0 and r.status[1] == 0
    assert r.summary(1.0)["unstable"] == 1 and r.rows()[0]["status"] != "ok"


def test_bad_inputs_raise(peg):
    policy = ConstantPush([0.0])
    with pytest.raises(ValueError, match=r"\(n, 7\)"):
        evaluate(policy, peg, torch.zeros(2, 6), 1.0)
    with pytest.raises(ValueError, match="time limits"):
        evaluate(policy, peg, fixed_start(peg)[None], 0.0)
    r = evaluate(policy, peg, fixed_start(peg)[None], 0.1)
    with pytest.raises(KeyError, match="evaluated limits"):
        r.success(20.0)


def test_starts():
    toy = make_task("toy_brick")
    assert fixed_start(toy).tolist() == pytest.approx(list(THESIS_FIXED_STARTS["toy_brick"]))
    a, b = heldout_starts(toy, 16, seed=0), heldout_starts(toy, 16, seed=0)
    assert a.shape == (16, 7) and torch.equal(a, b)
    assert toy.start_is_free(a.numpy()).all()
    # distinct from a training sampler seeded with the same seed, and from another evaluation seed
    train = toy.sample_start_poses(16, torch.Generator().manual_seed(0))
    assert not torch.allclose(a, train) and not torch.allclose(a, heldout_starts(toy, 16, seed=1))


def test_rewrite_positional():
    from skill_model.jobs import rewrite_positional

    out = rewrite_positional(["eval_skill.py", "--config-name", "sweep/k", "ck.pt", "eval.rollouts=3", "-m"])
    assert out[:3] == ["eval_skill.py", "--config-name", "sweep/k"] and out[4:] == ["eval.rollouts=3", "-m"]
    assert out[3] == f"checkpoint={Path('ck.pt').resolve()}"


def _tiny_dataset(path):
    from skill_model.synthetic import synthetic_demos

    demos = [dataset.Demo(x=d.x, x_dot=d.x_dot, f_h=d.f_h, t=d.t,
                          meta={"task": "toy_brick", "start_pose": d.x[0], "seed": i, "success": True})
             for i, d in enumerate(synthetic_demos(8, seed=0, min_steps=60, max_steps=90))]
    dataset.write_demos(path, demos, dataset.make_env_args("toy_brick", {}), valid_fraction=0.25, seed=0)


def _run(args, timeout=240):
    proc = subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.long
def test_eval_skill_script_on_a_tiny_checkpoint(tmp_path):
    data = tmp_path / "tiny.hdf5"
    _tiny_dataset(data)
    _run([ROOT / "scripts" / "train_skill.py", f"dataset={data}", f"hydra.run.dir={tmp_path / 'train'}", "progress=false",
          "threads=1", "train.batch_size=16", "train.eval_interval=5", "train.eval_samples=32", "train.memory=4",
          "train.iterations=5", "skill.param_budget=3000"])
    out = _run([ROOT / "scripts" / "eval_skill.py", tmp_path / "train" / "checkpoint.pt", f"hydra.run.dir={tmp_path / 'eval'}",
                "eval.rollouts=5", "eval.batch=3", "eval.time_limits=[0.2,0.3]", "eval.record_worlds=2", "threads=1",
                "progress=false", "eval.curves=true"])
    assert {"task", "rollouts", "success_rate", "median_time_s", "wall_s"} <= set(out)
    assert set(out["first_passage"]) == {"20mm", "10mm", "5mm", "2mm"}  # read off distance_curve.csv's curves
    assert out["task"] == "toy_brick" and out["rollouts"] == 5
    assert json.loads((tmp_path / "eval" / "results.json").read_text()) == out
    with open(tmp_path / "eval" / "rollouts.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 5
    # the figures agree with the per-rollout files they summarise (not merely lie in [0, 1]):
    # success at the longest limit is time_to_success <= 0.3 s, its share the success rate
    ok = [r["success_0.3s"] == "True" for r in rows]
    assert ok == [float(r["time_to_success_s"]) <= 0.3 + 1e-9 for r in rows]
    assert out["success_rate"] == pytest.approx(sum(ok) / 5)
    assert out["limits"]["0.2s"]["successes"] == sum(r["success_0.2s"] == "True" for r in rows) <= sum(ok)
    with open(tmp_path / "eval" / "distance_curve.csv") as fh:
        curve = np.array([[float(v) for v in line] for line in list(csv.reader(fh))[1:]])
    t, d_mm = curve[:, 0], curve[:, 1:]
    np.testing.assert_allclose(t, [0.0, 0.1, 0.2, 0.3], atol=1e-9)
    # the curve starts at each rollout's start distance and ends at its final distance (a failed rollout's)
    start_mm = [1e3 * math.dist([float(r[f"start_{k}"]) for k in "xyz"], [0.0, 0.0, 0.0]) for r in rows]
    np.testing.assert_allclose(d_mm[0], start_mm, atol=1e-3)
    for j, r in enumerate(rows):
        if r["status"] == "ok" and not ok[j]:
            for lim, i in (("0.2s", 2), ("0.3s", 3)):
                assert float(r[f"final_distance_mm_{lim}"]) == pytest.approx(d_mm[i, j], abs=1e-3)
    # first passage: the share of curves that came within each distance, fewer the closer
    for band, p in out["first_passage"].items():
        assert p["reached"] == pytest.approx(float((d_mm <= float(band[:-2])).any(axis=0).mean())), band
    reached = [out["first_passage"][b]["reached"] for b in ("20mm", "10mm", "5mm", "2mm")]
    assert reached == sorted(reached, reverse=True)  # (first_passage's values: tests/test_plateaus.py)
    for key in ("boxplot_png", "distance_png", "rrd"):
        assert Path(out[key]).stat().st_size > 0
    assert out["window"] is None  # the thesis' inference: the state carried from the start
    # on its training windows: N + 1 = 5 predictions, read from the checkpoint
    windowed = _run([ROOT / "scripts" / "eval_skill.py", tmp_path / "train" / "checkpoint.pt", "eval.window=trained",
                     f"hydra.run.dir={tmp_path / 'eval_window'}", "eval.rollouts=3", "eval.batch=3",
                     "eval.time_limits=[0.2]", "eval.record_worlds=0", "threads=1", "progress=false"])
    assert windowed["window"] == 5 and windowed["rollouts"] == 3
    bad = subprocess.run([sys.executable, ROOT / "scripts" / "eval_skill.py", tmp_path / "train" / "checkpoint.pt",
                          "eval.window=0", f"hydra.run.dir={tmp_path / 'eval_bad'}", "progress=false"],
                         capture_output=True, text=True, cwd=ROOT, timeout=240)
    assert bad.returncode != 0 and "eval.window must be null, trained or a positive number" in bad.stderr
    # relaunched into its folder with skip_done (a sweep's seed run again): the evaluated model is kept as it is
    (tmp_path / "eval" / "rollouts.csv").unlink()
    again = _run([ROOT / "scripts" / "eval_skill.py", tmp_path / "train" / "checkpoint.pt",
                  f"hydra.run.dir={tmp_path / 'eval'}", "skip_done=true", "progress=false"])
    assert again == out and not (tmp_path / "eval" / "rollouts.csv").exists()
    # a training-only results.json (older code, killed in evaluation) does not count: the model is evaluated again
    (tmp_path / "eval" / "results.json").write_text(json.dumps({"best_eval_loss": 1.0}))
    redone = _run([ROOT / "scripts" / "eval_skill.py", tmp_path / "train" / "checkpoint.pt",
                   f"hydra.run.dir={tmp_path / 'eval'}", "skip_done=true", "progress=false", "eval.rollouts=5",
                   "eval.batch=3", "eval.time_limits=[0.2,0.3]", "eval.record_worlds=0", "threads=1"])
    assert redone["rollouts"] == 5 and "success_rate" in redone and (tmp_path / "eval" / "rollouts.csv").is_file()


@pytest.mark.long
def test_baselines_sweep_smoke_and_plot(tmp_path):
    data = tmp_path / "tiny.hdf5"
    _tiny_dataset(data)
    sweep = tmp_path / "sweep"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "eval_skill.py"), "--config-name", "sweep/baselines_smoke",
                           f"dataset={data}", f"hydra.sweep.dir={sweep}"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = _run([ROOT / "scripts" / "plot_sweep.py", sweep])
    assert out["jobs"] == 4 and set(out["success_rate"]) == {f"skill={s}" for s in ("lstm_mdn", "lstm_mse", "mlp_mdn", "gru_mdn")}
    with open(sweep / "sweep.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["label"] for r in rows] == [f"skill={s}" for s in ("lstm_mdn", "lstm_mse", "mlp_mdn", "gru_mdn")]
    assert rows[2]["memory"] == "0" and all(int(r["iterations"]) == 10 and int(r["rollouts"]) == 3 for r in rows)
    assert (sweep / "sweep.png").stat().st_size > 0


class _Logged:
    """A policy wrapper that keeps every wrench it returned."""

    def __init__(self, inner):
        self.inner, self.num_worlds, self.wrenches = inner, inner.num_worlds, []

    def reset(self, mask=None):
        self.inner.reset(mask)

    def act(self, x, x_dot, f_h_prev):
        f = self.inner.act(x, x_dot, f_h_prev)
        self.wrenches.append(f.clone())
        return f


@pytest.mark.long
def test_teachers_in_closed_loop_act_exactly_as_in_their_recording():
    """The imitation-fidelity baseline is the recording's own people: from a recorded demo's start, with its
    operator and experience (0, the session's first trials), ``TeacherPolicy`` in ``evaluate`` applies the
    recorded wrench frame for frame until the demo succeeds (with the wrench clip off: the teach device already
    bounds it, and a wrench saturated at the bound may lose an ulp to the clip's rescaling)."""
    from skill_model.teachers import TeacherPolicy
    from warp_assembly.demos.operators import OperatorFamily
    from warp_assembly.demos.recorder import RecordConfig, record_demos

    task = make_task("toy_brick")
    B = 4
    demos, _ = record_demos(task, RecordConfig(num_demos=2, num_worlds=B, num_operators=12, seed=3, progress=False))
    first = [d for d in demos if d.meta["trial"] < B]
    assert first, "a first-batch trial must succeed"
    starts = torch.zeros(B, 7)
    for d in first:
        starts[d.meta["trial"]] = torch.as_tensor(d.x[0])
    for w in range(B):  # worlds without a kept demo start where one of them did
        if not starts[w].any():
            starts[w] = torch.as_tensor(first[0].x[0])
    teachers = _Logged(TeacherPolicy(task, B, OperatorFamily(), num_operators=12, session_trials=12, seed=3))
    result = evaluate(teachers, task, starts, 20.0, clip_wrench=False)
    applied = torch.stack(teachers.wrenches).numpy()  # (frames, B, 6)
    # the recording refills a world when its trial ends, which draws from the people's shared generator: the
    # streams agree until the first trial of the session ended, the first kept demo (whose last frame holds the
    # final state with zero wrench)
    n = min(len(d.f_h) for d in first) - 1
    for d in first:
        np.testing.assert_allclose(applied[:n, d.meta["trial"]], d.f_h[:n], rtol=0, atol=1e-6)  # 1 ulp seen
    d = min(first, key=lambda d: len(d.f_h))
    settle = RecordConfig().settle_frames  # the demo goes on for these frames after its first successful one
    assert result.time_to_success[d.meta["trial"]] == pytest.approx(d.meta["duration_s"] - (settle - 1) * 0.01, abs=1e-6)


@pytest.mark.long
def test_teachers_can_be_the_people_of_a_recording_as_they_were(tmp_path):
    """``recorded_people`` reads each training demo's person and trials-done back from a dataset (trial j of person
    j mod N comes after j // N of theirs); a ``TeacherPolicy`` given them draws every trial's pair from those."""
    from skill_model.teachers import TeacherPolicy, recorded_people
    from warp_assembly.demos.dataset import make_env_args, write_demos
    from warp_assembly.demos.operators import OperatorFamily
    from warp_assembly.demos.recorder import RecordConfig, record_demos

    task = make_task("toy_brick")
    demos, _ = record_demos(task, RecordConfig(num_demos=4, num_worlds=6, num_operators=2, seed=3, progress=False))
    write_demos(tmp_path / "d.hdf5", demos, make_env_args(task.name, task.sim_params.to_dict()), valid_fraction=0.0)
    ops, done = recorded_people(tmp_path / "d.hdf5", mask=None)
    trials = torch.tensor([d.meta["trial"] for d in demos])
    assert torch.equal(ops, trials % 2)
    torch.testing.assert_close(done, (trials // 2).float(), atol=1e-3, rtol=0)
    teachers = TeacherPolicy(task, 8, OperatorFamily(), num_operators=2, seed=3, recorded=(ops[:1], done[:1]))
    teachers.act(heldout_starts(task, 8, 0), torch.zeros(8, 6), torch.zeros(8, 6))
    person = teachers.people.take(ops[:1])
    expected = 1.0 - torch.exp(-done[:1].float() / person.learning_trials)
    torch.testing.assert_close(teachers._agent.experience, expected.expand(8))
    with pytest.raises(ValueError, match="person ids"):
        TeacherPolicy(task, 2, OperatorFamily(), num_operators=2, recorded=(torch.tensor([2]), torch.tensor([0.0])))


@pytest.mark.long
def test_a_copied_model_takes_over_its_evaluation_only_under_the_same_settings(tmp_path):
    """reuse_trained in a sweep job: the checkpoint copied from another sweep brings its evaluation along when that
    ran under the same settings — byte for byte what evaluating again gives — and is evaluated anew otherwise."""
    data = tmp_path / "tiny.hdf5"
    _tiny_dataset(data)
    sweeps = tmp_path / "sweeps"

    def job(folder, *extra):
        return _run([ROOT / "scripts" / "eval_skill.py", "--config-name", "sweep/base", "hydra.mode=RUN",
                     f"hydra.run.dir={folder}", f"dataset={data}", "train.batch_size=16", "train.eval_interval=5",
                     "train.eval_samples=32", "train.memory=4", "train.iterations=5", "skill.param_budget=3000",
                     "eval.rollouts=5", "eval.batch=5", "eval.time_limits=[0.3]", "eval.record_worlds=0",
                     "eval.variants=[{name:s1,strength:1.0,rollouts:3}]", *extra])

    first = job(sweeps / "a")
    assert first["evaluation_reused_from"] is None and first["evaluation"]["eval"]["rollouts"] == 5
    taken = job(sweeps / "b", f"reuse_trained={sweeps}")
    assert taken["train"]["reused_from"] == "a" and taken["evaluation_reused_from"] == "a"
    moved = ("train", "checkpoint", "evaluation_reused_from", "rollouts_csv", "boxplot_png", "distance_png", "variants")
    assert {k: v for k, v in taken.items() if k not in moved} == {k: v for k, v in first.items() if k not in moved}
    for name in ("rollouts.csv", "rollouts_s1.csv", "boxplot.png", "distance.png"):
        assert (sweeps / "b" / name).read_bytes() == (sweeps / "a" / name).read_bytes(), name
    assert taken["rollouts_csv"] == str(sweeps / "b" / "rollouts.csv")
    assert taken["variants"]["s1"]["rollouts_csv"] == str(sweeps / "b" / "rollouts_s1.csv")
    assert taken["checkpoint"] == str(sweeps / "b" / "checkpoint.pt")
    # the premise: the same model evaluated again gives those rollouts to the byte
    fresh = job(tmp_path / "fresh")
    for name in ("rollouts.csv", "rollouts_s1.csv"):
        assert (tmp_path / "fresh" / name).read_bytes() == (sweeps / "a" / name).read_bytes(), name
    # killed after taking over the checkpoint, before results.json: the rerun still knows where it came from
    (sweeps / "b" / "results.json").unlink()
    (sweeps / "b" / "rollouts.csv").unlink()
    again = job(sweeps / "b", f"reuse_trained={sweeps}")
    assert again["train"]["reused_from"] == "a" and again["evaluation_reused_from"] == "a"
    assert (sweeps / "b" / "rollouts.csv").read_bytes() == (sweeps / "a" / "rollouts.csv").read_bytes()
    # other evaluation settings: the checkpoint is taken over, the evaluation runs
    other = job(sweeps / "c", f"reuse_trained={sweeps}", "eval.rollouts=4", "eval.batch=4")
    assert other["train"]["reused_from"] in ("a", "b") and other["evaluation_reused_from"] is None
    assert other["rollouts"] == 4 and fresh["evaluation_reused_from"] is None
    # a file of the source lost since (a restored archive keeps no model figures): nothing is copied
    from skill_model.reuse import take_over_evaluation

    (tmp_path / "d").mkdir()
    assert take_over_evaluation(sweeps / "a", tmp_path / "d", first["evaluation"], first["train"]["identity"])
    assert take_over_evaluation(sweeps / "a", tmp_path / "d", first["evaluation"], "0" * 64) is None
    (sweeps / "a" / "distance.png").unlink()
    assert take_over_evaluation(sweeps / "a", tmp_path / "e", first["evaluation"], first["train"]["identity"]) is None
    assert not (tmp_path / "e").exists() or not any((tmp_path / "e").iterdir())
