"""A NaN or out-of-range input in one world flags that world and leaves every other world bit-identical:
the simulator, the skill policy and the FDCC controller (both implementations). Plus the boundary checks
that cannot be per world (shapes, dtypes, parameters) raise with what was expected and what was given."""

import math

import numpy as np
import pytest
import torch

from fdcc_batched import load_robot
from fdcc_batched.control import FDCC, ControllerConfig, Status
from fdcc_batched.control.controller import ControllerState
from skill_model.checkpoint import model_payload, save_checkpoint
from skill_model.model import ModelConfig
from skill_model.policy import SkillPolicy
from skill_model.synthetic import synthetic_demos
from skill_model.training import build_model
from warp_assembly.sim import AssemblySim, SimParams
from warp_assembly.sim.status import status_name
from warp_assembly.tasks.library import make_task

NAN, INF = math.nan, math.inf

# ----------------------------------------------------------------------------------------- simulator

SIM_BAD = [  # (value put into one wrench component, expected status name)
    (NAN, "nonfinite_input"), (INF, "nonfinite_input"), (-INF, "nonfinite_input"),
    (1e30, "wrench_out_of_range"), (-3e38, "wrench_out_of_range"), (2e4, "wrench_out_of_range"),
]


@pytest.fixture(scope="module")
def peg():
    return make_task("peg_in_hole")


def _sim_run(task, starts, wrenches, bad=None):
    """Run frames of ``wrenches (T, B, 6)``; ``bad = (frame, world, component, value)`` edits one entry."""
    sim = AssemblySim(task, starts.shape[0], threads=2)
    sim.reset(starts)
    states = []
    for t in range(wrenches.shape[0]):
        f = wrenches[t].clone()
        if bad is not None and bad[0] == t:
            f[bad[1], bad[2]] = bad[3]
        states.append(sim.step(f))
    return states


@pytest.mark.parametrize("value, reason", SIM_BAD)
def test_simulator_flags_the_bad_world_only(peg, value, reason):
    B, T = 8, 12
    g = torch.Generator().manual_seed(0)
    starts = peg.sample_start_poses(B, g)
    f = (torch.rand(T, B, 6, generator=g) * 2 - 1) * torch.tensor([peg.force_limit] * 3 + [peg.torque_limit] * 3)
    f[..., 2] -= 0.5 * peg.force_limit
    clean = _sim_run(peg, starts, f)
    for comp in (0, 4):
        if comp == 4 and value == 2e4:
            value = 2e3  # torque limit 1e3 N m
        hit = _sim_run(peg, starts, f, bad=(3, 5, comp, value))
        final = hit[-1]
        assert status_name(final.status[5]) == reason
        others = torch.arange(B) != 5
        for a, b in zip(clean, hit):
            for key in ("x", "x_dot", "contact_wrench", "max_depth", "contacts", "status"):
                assert torch.equal(getattr(a, key)[others], getattr(b, key)[others]), key
        # the flagged world is frozen at its last good state, finite
        assert torch.isfinite(final.x[5]).all() and torch.equal(final.x[5], hit[3].x[5])


def test_simulator_flag_and_reset_checks(peg):
    sim = AssemblySim(peg, 4)
    starts = peg.sample_start_poses(4, torch.Generator().manual_seed(1))
    s0 = sim.reset(starts)
    sim.flag(torch.tensor([False, True, False, False]))
    sim.flag([2], "penetration")
    push = torch.zeros(4, 6)
    push[:, 2] = -5.0
    s = sim.step(push)
    assert sim.unstable() == {1: "nonfinite_input", 2: "penetration"}
    assert torch.equal(s.x[1:3], s0.x[1:3]) and not torch.equal(s.x[0], s0.x[0])
    with pytest.raises(ValueError, match="reason must be one of"):
        sim.flag([0], "tired")
    sim.reset(starts[1:3], worlds=[1, 2])
    assert sim.unstable() == {}
    tw = torch.zeros(4, 6)
    tw[2, 1] = NAN
    with pytest.raises(ValueError, match=r"start_twists contain NaN or inf for worlds \[2\]"):
        sim.reset(starts, start_twists=tw)
    tw[2, 1] = 5.0
    with pytest.raises(ValueError, match=r"start_twists exceed max_speed 1.0 m/s for worlds \[2\]"):
        sim.reset(starts, start_twists=tw)
    bad = starts.clone()
    bad[3, 0] = INF
    with pytest.raises(ValueError, match=r"start_poses contain NaN or inf for worlds \[3\]"):
        sim.reset(bad)
    with pytest.raises(ValueError, match=r"start_twists must have shape \(4, 6\), got \(4, 5\)"):
        sim.reset(starts, start_twists=torch.zeros(4, 5))


@pytest.mark.parametrize("kwargs, match", [
    (dict(inertia=(NAN, 1e-5, 1e-5)), "inertia must be 3 finite positive"),
    (dict(inertia=(1e-5, INF, 1e-5)), "inertia must be 3 finite positive"),
    (dict(inertia=(1e-5, 1e-5)), "inertia must be 3 finite positive"),
    (dict(inertia=(1e-5, -1e-5, 1e-5)), "inertia must be 3 finite positive"),
    (dict(inertia="abc"), "inertia must be 3"),
    (dict(substeps=NAN), "substeps must be an integer >= 1"),
    (dict(substeps=1.5), "substeps must be an integer >= 1"),
    (dict(mass=NAN), "mass must be a finite value > 0"),
    (dict(d_lin=INF), "d_lin must be a finite value > 0"),
    (dict(mu=NAN), "mu must be finite and >= 0"),
    (dict(success_angle=4.0), "success_angle must be in"),
])
def test_sim_params_refuse_nan_and_out_of_range(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimParams(**kwargs)


# ----------------------------------------------------------------------------------------- policy

@pytest.fixture(scope="module")
def skill_model_():
    torch.manual_seed(0)
    return build_model(ModelConfig(units=8, k=3), synthetic_demos(3, 0, 40, 60), seed=0).eval()


def _policy_inputs(T, B, seed):
    g = torch.Generator().manual_seed(seed)
    x = 0.01 * torch.randn(T, B, 7, generator=g)
    x[..., 3] += 1.0
    x[..., 3:] /= x[..., 3:].norm(dim=-1, keepdim=True)
    return x, 0.01 * torch.randn(T, B, 6, generator=g), 3.0 * torch.randn(T, B, 6, generator=g)


POLICY_BAD = [  # (input index 0 x / 1 x_dot / 2 f_h_prev, column, value, expected status)
    (0, 0, NAN, 1), (0, 5, INF, 1), (1, 2, -INF, 1), (2, 3, NAN, 1), (2, 0, INF, 1),
    (0, 3, 2.0, 2), (0, 3, 0.0, 2), (0, 4, 0.5, 2),
]


@pytest.mark.parametrize("mode, hold", [("sample", 1), ("mean", 3)])
@pytest.mark.parametrize("which, col, value, code", POLICY_BAD)
def test_policy_flags_the_bad_world_only(skill_model_, mode, hold, which, col, value, code):
    B, T, bad_t, w = 6, 9, 4, 2
    inputs = _policy_inputs(T, B, 1)
    clean = SkillPolicy(skill_model_, B, mode=mode, hold=hold, seed=7)
    hit = SkillPolicy(skill_model_, B, mode=mode, hold=hold, seed=7)
    for t in range(T):
        args = [a[t] for a in inputs]
        a = clean.act(*args)
        if t == bad_t:
            args = [v.clone() for v in args]
            args[which][w, col] = value
        b = hit.act(*args)
        others = torch.arange(B) != w
        assert torch.equal(a[others], b[others])
        if t == bad_t:
            assert int(hit.status[w]) == code and int((hit.status != 0).sum()) == 1
            assert torch.equal(b[w], torch.zeros(6))
        else:
            assert int((hit.status != 0).sum()) == 0 and torch.isfinite(b).all()
    assert int(clean.status.abs().sum()) == 0


def test_policy_huge_finite_inputs_stay_finite(skill_model_):
    """Out-of-range but finite inputs (1e30 N) saturate the network: a finite wrench or a flag, never NaN."""
    B = 4
    x, xd, f = (a[0] for a in _policy_inputs(1, B, 2))
    f = f.clone()
    f[1] = 1e30
    xd = xd.clone()
    xd[2] = -1e30
    out = SkillPolicy(skill_model_, B, mode="sample").act(x, xd, f)
    assert torch.isfinite(out).all()


def test_policy_status_flags_the_simulator_world(skill_model_, peg, tmp_path):
    """evaluate(): a world whose skill input turns bad is frozen as unstable; the rest finish normally."""
    from skill_model.evaluation import evaluate

    path = save_checkpoint(tmp_path / "m.pt", model_payload(skill_model_))
    policy = SkillPolicy.from_checkpoint(path, num_worlds=4, mode="mean")
    act = policy.act

    def poisoned(x, x_dot, f_prev):  # the pose estimate of world 1 goes bad after 5 frames
        if policy._frame >= 5:
            x = x.clone()
            x[1, 0] = NAN
        return act(x, x_dot, f_prev)

    policy.act = poisoned
    starts = peg.sample_start_poses(4, torch.Generator().manual_seed(3))
    res = evaluate(policy, peg, starts, 0.2, device="cpu", progress=False)
    assert res.unstable.tolist() == [False, True, False, False]
    assert status_name(res.status[1]) == "nonfinite_input"


# ----------------------------------------------------------------------------------------- controller

CTRL_BAD = [  # (input name, row, column, value, expected Status)
    ("x_d", 0, NAN, Status.NONFINITE_INPUT), ("x_d", 4, INF, Status.NONFINITE_INPUT),
    ("x_dot_d", 1, -INF, Status.NONFINITE_INPUT), ("f_d", 2, NAN, Status.NONFINITE_INPUT),
    ("q", 3, NAN, Status.NONFINITE_INPUT), ("q_dot", 0, INF, Status.NONFINITE_INPUT),
    ("f", 5, NAN, Status.NONFINITE_INPUT),
    ("x_d", 3, 3.0, Status.BAD_QUATERNION), ("q", 1, 10.0, Status.Q_OUT_OF_RANGE),
    ("f", 0, 5000.0, Status.WRENCH_OUT_OF_RANGE), ("f_d", 4, 1e3, Status.WRENCH_OUT_OF_RANGE),
    ("f", 1, 1e300, Status.WRENCH_OUT_OF_RANGE),
]


@pytest.fixture(scope="module")
def ur10():
    return load_robot("ur10")


@pytest.mark.parametrize("fused", [True, False])
@pytest.mark.parametrize("name, col, value, code", CTRL_BAD)
def test_controller_flags_the_bad_robot_only(ur10, fused, name, col, value, code):
    B, cycles, bad_cycle, w = 5, 4, 1, 3
    ctrl = FDCC(ur10, ControllerConfig(K=50.0, D=5.0, integration="accumulating", iterations=2), fused=fused)
    g = torch.Generator().manual_seed(4)
    q0 = (2 * torch.rand(B, 6, generator=g, dtype=torch.float64) - 1)
    x_d = ctrl.pose(q0 + 0.2)
    z = torch.zeros(B, 6, dtype=torch.float64)
    runs = []
    for inject in (False, True):
        st = ctrl.initial_state(q0)
        outs = []
        for c in range(cycles):
            ins = dict(x_d=x_d.clone(), x_dot_d=z.clone(), f_d=z.clone(), q=st.q.clone(), q_dot=st.q_dot.clone(),
                       f=z.clone())
            if inject and c == bad_cycle:
                ins[name][w, col] = value
            out = ctrl.step(st, **ins)
            st = out.state
            outs.append(out)
        runs.append(outs)
    others = torch.arange(B) != w
    for a, b in zip(*runs):
        for key in ("q", "q_dot", "f_n", "status"):
            assert torch.equal(getattr(a, key)[others], getattr(b, key)[others]), key
        assert torch.isfinite(b.q).all() and torch.isfinite(b.q_dot).all()
    flagged = runs[1][bad_cycle]
    assert int(flagged.status[w]) == int(code) and int((flagged.status != 0).sum()) == 1
    assert torch.equal(flagged.q[w], runs[1][bad_cycle - 1].q[w])  # holds its last command


@pytest.mark.parametrize("fused", [True, False])
def test_controller_state_shapes_are_checked(ur10, fused):
    """The fused cycle hands raw pointers to a kernel over B rows: a wrong state shape must never get there."""
    ctrl = FDCC(ur10, ControllerConfig(), fused=fused)
    q = torch.zeros(4, 6, dtype=torch.float64)
    z = torch.zeros(4, 6, dtype=torch.float64)
    x_d = ctrl.pose(q)
    st = ctrl.initial_state(q)
    cases = [
        (ControllerState(q=st.q, q_dot=st.q_dot[:2], f_n=st.f_n, status=st.status), r"state.q_dot must have shape \(4, 6\), got \(2, 6\)"),
        (ControllerState(q=st.q, q_dot=st.q_dot, f_n=st.f_n[:, :3], status=st.status), r"state.f_n must have shape \(4, 6\), got \(4, 3\)"),
        (ControllerState(q=st.q, q_dot=st.q_dot.float(), f_n=st.f_n, status=st.status), r"state.q_dot must be torch.float64"),
        (ControllerState(q=st.q[:, :5], q_dot=st.q_dot, f_n=st.f_n, status=st.status), r"state.q must have shape \(4, 6\)"),
        (ControllerState(q=st.q[0], q_dot=st.q_dot, f_n=st.f_n, status=st.status), r"state.q must be a \(B, 6\) tensor"),
    ]
    for bad, match in cases:
        with pytest.raises((ValueError, TypeError), match=match):
            ctrl.step(bad, x_d, z, z, q, z, z)
    with pytest.raises(TypeError, match="state must be a ControllerState"):
        ctrl.step((st.q, st.q_dot, st.f_n), x_d, z, z, q, z, z)
    with pytest.raises(ValueError, match=r"q_dot must have shape \(4, 6\), got \(3, 6\)"):
        ctrl.step(st, x_d, z, z, q, z[:3], z)
    with pytest.raises(TypeError, match=r"f must be torch.float64"):
        ctrl.step(st, x_d, z, z, q, z, z.float())


def test_bad_input_counts():
    """The closing note's table counts these (each row is one bad input tried at its boundary)."""
    counts = {"simulator f_h": len(SIM_BAD) * 2, "policy inputs": len(POLICY_BAD) * 2,
              "controller inputs": len(CTRL_BAD) * 2}
    assert all(v > 0 for v in counts.values())
    np.testing.assert_equal(sum(counts.values()), 12 + 16 + 24)
