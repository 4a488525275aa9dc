"""Human-like demonstrators: successful, varied demos; consistency with the simulator; what operators see."""

import inspect
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from assembly_common.pose import quat_from_rotvec, quat_to_rotvec
from warp_assembly.demos import (
    MODES,
    STRATEGIES,
    HumanLikeDemonstrator,
    OperatorFamily,
    RecordConfig,
    plan_for_task,
    record_demos,
    sample_operators,
)
from warp_assembly.demos.dataset import load_demos
from warp_assembly.demos.teach_device import TeachDeviceModel
from warp_assembly.sim import AssemblySim
from warp_assembly.tasks.library import make_task

ROOT = Path(__file__).resolve().parents[1]
FIXED_TOY_START = {"nominal": (0.035, 0.0, 0.010), "position_range": (0.0, 0.0, 0.0), "tilt_max": 0.0, "yaw_max": 0.0}


@pytest.fixture(scope="module")
def toy_fixed():
    """Toy brick with every start at Fig. 3.12's x = [35 mm, 0, 10 mm], untilted."""
    return make_task("toy_brick", start=FIXED_TOY_START)


@pytest.fixture(scope="module")
def toy_demos(toy_fixed):
    cfg = RecordConfig(num_demos=4, num_worlds=6, num_operators=6, max_duration_s=40.0, seed=3, progress=False)
    return record_demos(toy_fixed, cfg)


def _signal_differs(a: np.ndarray, b: np.ndarray) -> bool:
    n = min(len(a), len(b))
    return float(np.abs(a[:n] - b[:n]).max()) > 1.0


@pytest.mark.long
def test_toy_brick_demos_from_one_start_succeed_and_differ(toy_demos, toy_fixed):
    demos, stats = toy_demos
    assert len(demos) == 4 and all(d.meta["success"] for d in demos)
    for d in demos:
        np.testing.assert_allclose(d.x[0], [0.035, 0, 0.010, 1, 0, 0, 0], atol=1e-6)
        assert np.linalg.norm(d.x[-1, :3]) <= toy_fixed.sim_params.success_tolerance
        assert np.abs(d.f_h[:, :3]).max() <= toy_fixed.force_limit + 1e-4
        assert np.abs(d.f_h[:, 3:]).max() <= toy_fixed.torque_limit + 1e-5
        np.testing.assert_array_equal(d.f_h[-1], 0.0)
        np.testing.assert_allclose(np.diff(d.t), 0.01, atol=1e-12)
    durations = sorted(d.meta["duration_s"] for d in demos)
    assert len(set(durations)) == len(durations), "same start, different people: durations must differ"
    for i in range(len(demos)):
        for j in range(i + 1, len(demos)):
            assert _signal_differs(demos[i].f_h, demos[j].f_h)
    assert stats.successes >= 4 and stats.summary()["demos"] == 4


def test_peg_in_hole_demos_succeed_and_differ():
    task = make_task("peg_in_hole", start={"position_range": (0.0, 0.0, 0.0), "tilt_max": 0.0, "yaw_max": 0.0})
    cfg = RecordConfig(num_demos=3, num_worlds=4, num_operators=4, max_duration_s=30.0, seed=1, progress=False)
    demos, _ = record_demos(task, cfg)
    assert len(demos) == 3
    for d in demos:
        assert np.linalg.norm(d.x[-1, :3]) <= task.sim_params.success_tolerance
    assert _signal_differs(demos[0].f_h, demos[1].f_h) and _signal_differs(demos[1].f_h, demos[2].f_h)


def test_resimulating_f_h_reproduces_the_recorded_poses(toy_demos, toy_fixed):
    demo = toy_demos[0][0]
    sim = AssemblySim(toy_fixed, 1)
    sim.reset(torch.as_tensor(demo.x[:1]))
    xs = [sim.step(torch.as_tensor(f[None])).x[0].numpy() for f in demo.f_h[:-1]]
    np.testing.assert_allclose(np.stack(xs), demo.x[1:], atol=2e-5)


def test_operators_only_see_pose_and_motion():
    params = list(inspect.signature(HumanLikeDemonstrator.act).parameters)
    assert params == ["self", "x", "x_dot"]
    agent, ops, _ = _agent(2)
    agent.begin(torch.arange(2), _still(2), ops, torch.zeros(2))
    with pytest.raises(ValueError, match="x_dot"):
        agent.act(_still(2), torch.zeros(2, 12))  # a twist + contact-wrench stack is refused


def _agent(n: int, family: OperatorFamily | None = None, seed: int = 0):
    task = make_task("toy_brick")
    plan = plan_for_task(task)
    g = torch.Generator().manual_seed(seed)
    ops = sample_operators(family or OperatorFamily(), n, (len(plan.wiggle_axes), len(plan.tilt_axes), len(plan.press_dirs)), g)
    agent = HumanLikeDemonstrator(plan, TeachDeviceModel.from_bounds(task.force_limit, task.torque_limit), n, g)
    return agent, ops, plan


def _still(n: int) -> torch.Tensor:
    x = torch.zeros(n, 7)
    x[:, 0], x[:, 2], x[:, 3] = 0.060, 0.010, 1.0  # far from every waypoint: nothing is reached
    return x


def test_reaction_latency_is_the_operators_delay():
    quiet = OperatorFamily(noise=(0.0, 0.0), hesitation=(0.0, 0.0), latency_s=(0.05, 0.05), anticipation=(0.0, 0.0),
                           stall_window=(100.0, 100.0))
    agent, ops, _ = _agent(1, quiet)
    x = _still(1)
    agent.begin(torch.arange(1), x, ops, torch.zeros(1))
    before = [agent.act(x, torch.zeros(1, 6)) for _ in range(10)]
    moved = x.clone()
    moved[:, 2] = 0.020  # the part jumps 10 mm up: the operator pushes down, 5 frames later
    after = [agent.act(moved, torch.zeros(1, 6)) for _ in range(8)]
    f_z = torch.cat(before + after)[:, 2]
    assert torch.allclose(f_z[:15], f_z[0].expand(15))
    assert f_z[15] < f_z[14] - 1.0


def test_opposite_wigglers_average_out():
    agent, ops, plan = _agent(2, OperatorFamily(noise=(0.0, 0.0), hesitation=(0.0, 0.0), stall_window=(0.3, 0.3)))
    # two people alike except for the sense of their wiggle, both preferring to wiggle when stuck
    for name in ops.__dict__:
        getattr(ops, name)[1] = getattr(ops, name)[0]
    ops.strategy_weights[:] = torch.nn.functional.one_hot(torch.tensor(STRATEGIES.index("wiggle")), len(STRATEGIES)).float()
    ops.wiggle_sign[:] = torch.tensor([1.0, -1.0])
    ops.wiggle_axis[:] = 0  # about z, where the servo torque is small, so the device bound never clips
    ops.wiggle_amp[:] = 0.5
    x = _still(2)
    agent.begin(torch.arange(2), x, ops, torch.zeros(2))
    agent.phase[:] = 0.0
    agent.force_scale[:] = 1.0
    agent.time_scale[:] = 1.0
    f, both = [], []
    for _ in range(150):  # stuck: the part never moves
        f.append(agent.act(x, torch.zeros(2, 6)))
        both.append(bool((agent.mode == MODES.index("wiggle")).all()))
    base = f[0][:, 3:]  # before the stall: the plain servo torque
    f = torch.stack(f)[torch.tensor(both)]
    assert len(f) >= 30, "both should wiggle for a while after stalling"
    axis = plan.wiggle_axes[ops.wiggle_axis[0]]
    tau = f[:, :, 3:] @ axis  # (frames, 2) wiggle torque of each person
    wiggle = tau - base @ axis
    assert wiggle.abs().max() > 0.5
    torch.testing.assert_close(wiggle[:, 0], -wiggle[:, 1], atol=1e-5, rtol=0)  # averaging loses the wiggle


def test_operator_traits_lie_in_the_family_ranges():
    fam = OperatorFamily()
    ops = sample_operators(fam, 200, (3, 2, 3), torch.Generator().manual_seed(0))
    for name in ("force_level", "latency_s", "wiggle_freq", "hesitation"):
        lo, hi = getattr(fam, name)
        v = getattr(ops, name)
        assert float(v.min()) >= lo and float(v.max()) <= hi and float(v.std()) > 0.1 * (hi - lo)
    torch.testing.assert_close(ops.strategy_weights.sum(1), torch.ones(200))
    assert set(ops.wiggle_sign.tolist()) == {-1.0, 1.0} and len(set(ops.wiggle_axis.tolist())) == 3
    with pytest.raises(ValueError, match="force_level"):
        OperatorFamily(force_level=(0.9, 0.1))


def test_experience_makes_operators_quicker():
    agent, ops, _ = _agent(400)
    x = _still(400)
    agent.begin(torch.arange(200), x[:200], ops.take(torch.arange(200)), torch.zeros(200))
    agent.begin(torch.arange(200, 400), x[200:], ops.take(torch.arange(200)), torch.full((200,), 200.0))
    assert float(agent.time_scale[200:].mean()) < 0.7 * float(agent.time_scale[:200].mean())


def test_quat_to_rotvec_inverts_quat_from_rotvec():
    rv = torch.randn(64, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    rv = rv / rv.norm(dim=1, keepdim=True) * torch.linspace(0.0, 3.0, 64, dtype=torch.float64)[:, None]
    q = quat_from_rotvec(rv)
    torch.testing.assert_close(quat_to_rotvec(q), rv, atol=1e-9, rtol=0)
    torch.testing.assert_close(quat_to_rotvec(-q), rv, atol=1e-9, rtol=0)  # q and -q: the same rotation


@pytest.mark.long
def test_recording_is_deterministic_under_a_seed(toy_fixed):
    cfg = RecordConfig(num_demos=1, num_worlds=2, num_operators=2, max_duration_s=30.0, seed=5, progress=False)
    sim = AssemblySim(toy_fixed, 2)  # reused: a run resets every world it uses
    a, _ = record_demos(toy_fixed, cfg, sim=sim)
    b, _ = record_demos(toy_fixed, cfg, sim=sim)
    c, _ = record_demos(toy_fixed, replace(cfg, seed=6), sim=sim)
    for da, db in zip(a, b):
        np.testing.assert_array_equal(da.f_h, db.f_h)
        np.testing.assert_array_equal(da.x, db.x)
    assert _signal_differs(a[0].f_h, c[0].f_h)


@pytest.mark.long
def test_draining_keeps_the_first_successes_in_trial_order_not_the_first_to_finish(toy_fixed):
    """Eight people start at once and three demos are wanted: stopping at the third success keeps the three
    quickest trials; draining lets every started trial end and keeps the three lowest-numbered successes, so
    slow trials are not cut off. Both runs are the same session until the third success: each of its kept trials
    also succeeds when drained, so the drained indices are no larger, one by one."""
    cfg = RecordConfig(num_demos=3, num_worlds=8, num_operators=8, max_duration_s=40.0, seed=3, progress=False,
                       drain=False)
    sim = AssemblySim(toy_fixed, 8)
    cut, _ = record_demos(toy_fixed, cfg, sim=sim)
    streamed: list = []
    drained, _ = record_demos(toy_fixed, replace(cfg, drain=True), sim=sim, on_demos=streamed.extend)
    cut_trials = sorted(d.meta["trial"] for d in cut)
    drained_trials = [d.meta["trial"] for d in drained]
    assert len(drained) == 3 and drained_trials == sorted(drained_trials)  # released in order of trial
    assert [d.meta["trial"] for d in streamed] == drained_trials  # and streamed exactly as kept
    assert all(a <= b for a, b in zip(drained_trials, cut_trials)) and drained_trials != cut_trials
    cut_s, drained_s = sorted(d.meta["duration_s"] for d in cut), sorted(d.meta["duration_s"] for d in drained)
    assert max(drained_s) > max(cut_s)  # the slower trials the cut-off lost


@pytest.mark.long
def test_a_persons_experience_counts_their_earlier_trials_in_session_order(toy_fixed):
    """Six worlds start at once with two people taking turns: trial j is person j mod 2's (j // 2)-th trial.
    The behaviour before the fix (``session_experience=False``) gave every trial of that first batch experience 0."""
    cfg = RecordConfig(num_demos=3, num_worlds=6, num_operators=2, max_duration_s=40.0, seed=3, progress=False)
    sim = AssemblySim(toy_fixed, 6)
    for session, demos in ((True, record_demos(toy_fixed, cfg, sim=sim)[0]),
                           (False, record_demos(toy_fixed, replace(cfg, session_experience=False), sim=sim)[0])):
        first_batch = [d for d in demos if d.meta["trial"] < 6]
        assert any(d.meta["trial"] >= 2 for d in first_batch)  # a trial after an earlier one of its person
        for d in demos if session else first_batch:
            op, trial = d.meta["operator"], d.meta["trial"]
            done = trial // 2 if session else 0
            assert op["id"] == trial % 2
            assert op["experience"] == pytest.approx(1.0 - np.exp(-done / op["learning_trials"]), rel=1e-5)


@pytest.mark.long
def test_record_demos_script_writes_a_loadable_dataset(tmp_path):
    out = tmp_path / "run"
    data = tmp_path / "demos.hdf5"
    cmd = [sys.executable, str(ROOT / "scripts" / "record_demos.py"), "num_demos=2", "num_worlds=3", "num_operators=2",
           "max_duration_s=30", f"dataset={data}", f"hydra.run.dir={out}", "write_every=1"]
    subprocess.run(cmd, check=True, cwd=tmp_path, capture_output=True, timeout=300)
    ds = load_demos(data)
    assert len(ds) == 2 and ds.env_args["env_name"] == "toy_brick"
    assert all(d.meta["operator"]["id"] in (0, 1) for d in ds.demos)
    res = json.loads((out / "results.json").read_text())
    assert res["demos"] == 2 and res["dataset_demos"] == 2 and 0 < res["success_ratio"] <= 1
    assert len(res["duration_quartiles_s"]) == 3
