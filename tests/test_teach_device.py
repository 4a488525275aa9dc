"""Teach device: mapping and bounds, input devices, and the teleoperation session against a fake sim."""

import os
import sys
import types
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
import pytest
import rerun as rr
import torch

from warp_assembly.demos.dataset import load_demos, make_env_args
from warp_assembly.demos.teach_device import (
    FakeDevice,
    KeyboardDevice,
    KeyboardMapper,
    SpaceMouseDevice,
    TeachDeviceModel,
    displacement_to_wrench,
    make_input_device,
)
from warp_assembly.demos.teleop import TRAIL_PIECE, RerunViewer, SessionConfig, TerminalStatus, record_demo, run_session

BOUND = torch.tensor([34.0, 34.0, 34.0, 3.4, 3.4, 3.4])


# ---------------------------------------------------------------- device model


def test_linear_inside_bounds_and_clipped_outside():
    gen = torch.Generator().manual_seed(0)
    K = torch.randn(6, 6, generator=gen) * BOUND[:, None] / 2
    d = torch.rand(64, 6, generator=gen) * 2 - 1
    f = displacement_to_wrench(d, K, BOUND)
    raw = d @ K.T
    inside = (raw.abs() <= BOUND).all(dim=1)
    assert inside.any() and (~inside).any()
    torch.testing.assert_close(f[inside], raw[inside])
    assert (f.abs() <= BOUND + 1e-6).all()
    torch.testing.assert_close(f, torch.maximum(torch.minimum(raw, BOUND), -BOUND))


def test_from_bounds_reaches_the_thesis_bounds_at_full_displacement():
    model = TeachDeviceModel.from_bounds()
    torch.testing.assert_close(model(torch.ones(6)), BOUND)
    torch.testing.assert_close(model(-0.5 * torch.ones(1, 6)), -0.5 * BOUND[None])
    torch.testing.assert_close(model(torch.full((6,), 3.0)), BOUND)  # device overshoot is clamped
    strong = TeachDeviceModel.from_bounds(20.0, 2.0, gain=2.0)
    torch.testing.assert_close(strong(torch.full((6,), 0.25)), torch.tensor([10.0] * 3 + [1.0] * 3))
    torch.testing.assert_close(strong(torch.full((6,), 0.9)), torch.tensor([20.0] * 3 + [2.0] * 3))
    flipped = TeachDeviceModel.from_bounds(axis_signs=(1, -1, 1, 1, 1, -1))
    torch.testing.assert_close(flipped(torch.ones(6)), BOUND * torch.tensor([1, -1, 1, 1, 1, -1.0]))


def test_deadband_is_continuous_and_keeps_full_scale():
    model = TeachDeviceModel.from_bounds(deadband=0.1)
    d = torch.tensor([[0.05, -0.1, 0.1 + 1e-4, 0.55, 1.0, -1.0]])
    f = model(d)[0]
    assert f[0] == 0 and f[1] == 0
    assert 0 < f[2] < 34 * 1e-3
    torch.testing.assert_close(f[3:], torch.tensor([0.5 * 3.4, 3.4, -3.4]))


def test_bad_inputs_raise():
    model = TeachDeviceModel.from_bounds()
    with pytest.raises(ValueError, match=r"\(B, 6\)"):
        displacement_to_wrench(torch.zeros(2, 5), model.stiffness, model.bound)
    with pytest.raises(ValueError, match="non-finite"):
        model(torch.tensor([float("nan")] + [0.0] * 5))
    with pytest.raises(ValueError, match="stiffness"):
        TeachDeviceModel(torch.eye(5), BOUND)
    with pytest.raises(ValueError, match="axis_signs"):
        TeachDeviceModel.from_bounds(axis_signs=(1, 2, 1, 1, 1, 1))
    with pytest.raises(ValueError, match="unknown input device"):
        make_input_device("joystick")


# ---------------------------------------------------------------- input devices


def test_fake_device_replays_script_then_quits():
    script = np.arange(12.0).reshape(2, 6) / 12
    dev = FakeDevice(script, events={1: ["abort"]})
    r0, r1, r2 = dev.read(), dev.read(), dev.read()
    np.testing.assert_array_equal(r0.displacement, script[0])
    assert r0.events == frozenset() and r1.events == {"abort"}
    assert r2.events == {"quit"} and not r2.displacement.any()
    with pytest.raises(ValueError, match="unknown device events"):
        FakeDevice(script, events={0: ["explode"]})


def test_keyboard_mapper_latches_steps():
    m = KeyboardMapper(step=0.25)
    m.feed("ddd" + "ssssss" + "ii" + "u")
    r = m.reading()
    np.testing.assert_allclose(r.displacement, [0.75, -1.0, 0, 0, 0.5, -0.25])
    assert r.events == frozenset()
    m.feed("zz ")  # unknown keys ignored, space rests
    assert not m.reading().displacement.any()
    m.feed("rb")
    r = m.reading()
    assert r.events == {"abort"} and not r.displacement.any()  # abort also returns to rest
    assert m.reading().events == frozenset()  # events are delivered once
    m.feed("q")
    assert m.reading().events == {"quit"}
    m.feed("dd")
    m.rest()
    assert not m.reading().displacement.any()


def test_arrow_and_function_keys_do_not_quit():
    m = KeyboardMapper(step=0.25)
    m.feed("\x1b[A\x1bOB" + "d" + "\x1b[1;5C\x1b[15~" + "w")  # up, down (SS3), d, ctrl-right, F5, w
    r = m.reading()
    assert r.events == frozenset()
    np.testing.assert_allclose(r.displacement, [0.25, 0.25, 0, 0, 0, 0])
    m.feed("\x1b")  # Esc alone quits
    assert m.reading().events == {"quit"}


def test_keyboard_device_reads_a_stream_without_blocking():
    rfd, wfd = os.pipe()
    with os.fdopen(rfd, "r") as stream:
        dev = KeyboardDevice(stream, step=0.5)
        assert not dev.read().displacement.any()  # nothing typed: returns at once
        os.write(wfd, b"wwl")
        np.testing.assert_allclose(dev.read().displacement, [0, 1.0, 0, 0.5, 0, 0])
        os.close(wfd)
        assert dev.read().events == {"quit"}  # end of input
        dev.close()


State = namedtuple("State", "t x y z roll pitch yaw buttons")


def test_spacemouse_device_with_a_stand_in_library(monkeypatch):
    states = iter(
        [
            State(0, 0.1, -0.2, 0.3, 0.4, -0.5, 1.4, [0, 0]),
            State(0, 0, 0, 0, 0, 0, 0, [1, 0]),
            State(0, 0, 0, 0, 0, 0, 0, [1, 0]),
            State(0, 0, 0, 0, 0, 0, 0, [0, 1]),
        ]
    )
    lib = types.SimpleNamespace(open=lambda: True, read=lambda: next(states), closed=[])
    lib.close = lambda: lib.closed.append(True)
    monkeypatch.setitem(sys.modules, "pyspacemouse", lib)
    dev = SpaceMouseDevice()
    r = dev.read()
    np.testing.assert_allclose(r.displacement, [0.1, -0.2, 0.3, 0.4, -0.5, 1.0])
    assert r.events == frozenset()
    assert dev.read().events == {"abort"}
    assert dev.read().events == frozenset()  # held button: one event per press
    assert dev.read().events == {"quit"}
    dev.close()
    dev.close()
    assert lib.closed == [True]
    monkeypatch.setitem(sys.modules, "pyspacemouse", types.SimpleNamespace(open=lambda: None))
    with pytest.raises(RuntimeError, match="no SpaceMouse"):
        SpaceMouseDevice()


def test_spacemouse_missing_library_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyspacemouse", None)
    with pytest.raises(ImportError, match=r"compliant-assembly\[spacemouse\]"):
        make_input_device("spacemouse")


# ---------------------------------------------------------------- session with a fake simulator

D_LIN, D_ROT, DT, TOL = 100.0, 1.0, 0.01, 1e-3


@dataclass
class FakeState:
    x: torch.Tensor
    x_dot: torch.Tensor
    contact_wrench: torch.Tensor
    status: torch.Tensor
    time: float


class FakeSim:
    """Contact-free eq. 3.7: x_dot = f_h / d; success within TOL of the goal position."""

    def __init__(self, fail_at_step: int | None = None):
        self.fail_at_step = fail_at_step
        self.steps = 0

    def reset(self, start_poses):
        assert start_poses.shape == (1, 7) and start_poses.dtype == torch.float32
        self.x = start_poses.clone()
        self.time = 0.0

    def step(self, f_h):
        assert f_h.shape == (1, 6) and f_h.dtype == torch.float32
        self.steps += 1
        twist = torch.cat([f_h[:, :3] / D_LIN, f_h[:, 3:] / D_ROT], dim=1)
        w = twist[:, 3:]
        q = self.x[:, 3:]
        dq = 0.5 * torch.stack(  # [0, w] (x) q
            [
                -(w * q[:, 1:]).sum(1),
                q[:, 0] * w[:, 0] + w[:, 1] * q[:, 3] - w[:, 2] * q[:, 2],
                q[:, 0] * w[:, 1] + w[:, 2] * q[:, 1] - w[:, 0] * q[:, 3],
                q[:, 0] * w[:, 2] + w[:, 0] * q[:, 2] - w[:, 1] * q[:, 1],
            ],
            dim=1,
        )
        q = q + DT * dq
        self.x = torch.cat([self.x[:, :3] + DT * twist[:, :3], q / q.norm(dim=1, keepdim=True)], dim=1)
        self.time += DT
        status = torch.zeros(1, dtype=torch.int32)
        if self.fail_at_step is not None and self.steps >= self.fail_at_step:
            status[:] = 3
        return FakeState(self.x.clone(), twist, torch.zeros(1, 6), status, self.time)

    def goal_distance(self):
        return self.x[:, :3].norm(dim=1)

    def success(self):
        return self.goal_distance() < TOL


class FakeTask:
    name = "fake_peg"

    def sample_start_poses(self, n, generator):
        s = 0.008 + 0.004 * torch.rand(n, generator=generator)
        poses = torch.zeros(n, 7)
        poses[:, 0], poses[:, 3] = s, 1.0
        return poses


ENV = make_env_args("fake_peg", {"d_lin": D_LIN, "d_rot": D_ROT, "dt": DT})
PUSH = np.array([-0.1, 0.0, 0.0, 0.0, 0.0, 0.3])  # -3.4 N along x, 1.02 N m about z
FAST = SessionConfig(realtime=False, seed=5)


def pushing_script(n_frames: int, lead_zeros: int = 4) -> np.ndarray:
    return np.concatenate([np.zeros((lead_zeros, 6)), np.tile(PUSH, (n_frames, 1))])


def test_session_records_successful_demos_consistent_with_the_sim(tmp_path):
    path = tmp_path / "teleop.hdf5"
    model = TeachDeviceModel.from_bounds()
    outcomes = run_session(FakeSim(), FakeTask(), model, FakeDevice(pushing_script(400)), path, ENV, n_demos=3, cfg=FAST)
    assert [o.reason for o in outcomes] == ["success"] * 3
    ds = load_demos(path)
    assert ds.keys == ["demo_0", "demo_1", "demo_2"] and ds.env_args == ENV
    starts = FakeTask().sample_start_poses(1, torch.Generator().manual_seed(5))  # first start pose
    np.testing.assert_allclose(ds.demos[0].x[0], starts[0].numpy(), atol=1e-7)
    f_push = model(torch.tensor(PUSH)).numpy()
    for demo in ds.demos:
        T = demo.num_samples
        # every recorded frame is a push (the leading rest frames were not recorded), last f_h = 0
        np.testing.assert_allclose(demo.f_h[:-1], np.tile(f_push, (T - 1, 1)), rtol=1e-6)
        assert not demo.f_h[-1].any()
        # x[k+1] follows from x[k] and f_h[k] through the simulator's dynamics
        np.testing.assert_allclose(np.diff(demo.x[:, 0]), demo.f_h[:-1, 0] / D_LIN * DT, atol=1e-6)
        np.testing.assert_allclose(demo.x_dot[1:, 5], demo.f_h[:-1, 5] / D_ROT, rtol=1e-6)
        np.testing.assert_allclose(demo.t, np.arange(T) * DT, atol=1e-9)
        assert np.linalg.norm(demo.x[-1, :3]) < TOL <= np.linalg.norm(demo.x[-2, :3])
        assert demo.meta["duration_s"] == pytest.approx((T - 1) * DT)
        assert demo.meta["operator"]["device"] == "fake" and demo.meta["seed"] == 5
        assert demo.meta["operator"]["teach_device"]["bound"] == pytest.approx(BOUND.tolist())
    # the file's action scale is the device's bound, so its actions normalise into [-1, 1]
    np.testing.assert_array_equal(ds.action_scale, BOUND.numpy().astype(np.float64))
    assert [d.meta["session_trial"] for d in ds.demos] == [0, 1, 2]
    assert len({d.num_samples for d in ds.demos}) > 1  # different random start poses


def test_aborted_failed_and_timed_out_attempts_are_discarded(tmp_path):
    path = tmp_path / "teleop.hdf5"
    model = TeachDeviceModel.from_bounds()
    device = FakeDevice(pushing_script(300), events={10: ["abort"]})
    outcomes = run_session(FakeSim(), FakeTask(), model, device, path, ENV, n_demos=2, cfg=FAST)
    assert [o.reason for o in outcomes] == ["aborted", "success", "success"]
    assert load_demos(path).keys == ["demo_0", "demo_1"]
    assert [d.meta["session_trial"] for d in load_demos(path).demos] == [1, 2]

    broken = run_session(FakeSim(fail_at_step=5), FakeTask(), model, FakeDevice(pushing_script(20)), tmp_path / "b.h5", ENV, n_demos=1, cfg=FAST)
    assert broken[0].reason == "sim_error" and broken[-1].reason == "quit"
    assert not (tmp_path / "b.h5").exists()

    slow = SessionConfig(realtime=False, max_duration_s=0.1)
    timed = run_session(FakeSim(), FakeTask(), model, FakeDevice(pushing_script(25)), tmp_path / "c.h5", ENV, n_demos=1, cfg=slow)
    assert [o.reason for o in timed] == ["timeout", "timeout", "quit"]
    assert timed[0].frames == 10
    assert not (tmp_path / "c.h5").exists()


def test_sessions_append_to_one_dataset(tmp_path):
    path = tmp_path / "teleop.hdf5"
    model = TeachDeviceModel.from_bounds()
    for seed in (1, 2):
        cfg = SessionConfig(realtime=False, seed=seed)
        run_session(FakeSim(), FakeTask(), model, FakeDevice(pushing_script(200)), path, ENV, n_demos=2, cfg=cfg)
    ds = load_demos(path)
    assert [d.meta["order"] for d in ds.demos] == [0, 1, 2, 3]
    assert [d.meta["seed"] for d in ds.demos] == [1, 1, 2, 2]
    assert set(ds.masks["train"]) | set(ds.masks["valid"]) == set(ds.keys)


def test_realtime_pacing_sleeps_one_frame_per_step():
    now = [0.0]
    slept = []

    def sleep(s):
        slept.append(s)
        now[0] += s

    cfg = SessionConfig(realtime=True, frame_dt=0.01, wait_for_motion=False)
    out = record_demo(
        FakeSim(), TeachDeviceModel.from_bounds(), FakeDevice(np.tile(PUSH, (200, 1))), FakeTask().sample_start_poses(1, torch.Generator().manual_seed(0))[0],
        task_name="fake_peg", cfg=cfg, clock=lambda: now[0], sleep=sleep,
    )  # fmt: skip
    assert out.kept
    assert len(slept) == out.frames - 1
    assert now[0] == pytest.approx(0.01 * (out.frames - 1))


def test_rerun_viewer_writes_a_recording(tmp_path):
    rrd = tmp_path / "teleop.rrd"
    viewer = RerunViewer(mode="none", save_path=rrd)
    assert viewer.live.mode == "none" and viewer.live.rrd_path == str(rrd)
    outcomes = run_session(
        FakeSim(), FakeTask(), TeachDeviceModel.from_bounds(), FakeDevice(pushing_script(100)), tmp_path / "d.h5", ENV,
        n_demos=1, cfg=FAST, viewer=viewer,
    )  # fmt: skip
    viewer.close()
    assert outcomes[0].kept
    assert rrd.stat().st_size > 1000


def test_rerun_viewer_trail_is_whole_and_each_frame_logs_a_bounded_piece(tmp_path):
    viewer = RerunViewer(mode="none", save_path=tmp_path / "trail.rrd")
    strips, cleared, real_log = {}, [], viewer.rec.log

    def spy(path, entity, **kwargs):
        if path.startswith("world/trail/") and isinstance(entity, rr.Clear):
            cleared.append(path)
        elif path.startswith("world/trail/"):
            strips[path] = np.asarray(entity.strips.as_arrow_array().to_pylist()[0])
            assert len(strips[path]) <= TRAIL_PIECE + 1  # not the whole trail every frame
        return real_log(path, entity, **kwargs)

    viewer.rec.log = spy
    xs = np.cumsum(np.random.default_rng(0).normal(size=(2 * TRAIL_PIECE + 37, 3)), axis=0) * 1e-4
    viewer.start_demo(0, np.r_[xs[0], 1, 0, 0, 0])
    for k, p in enumerate(xs):
        viewer.log_frame(0.01 * k, np.r_[p, 1, 0, 0, 0], np.zeros(6), float(np.linalg.norm(p)))
    assert not cleared
    viewer.start_demo(1, np.r_[xs[0], 1, 0, 0, 0])  # the next attempt starts without the last one's trail
    assert cleared == ["world/trail/0", "world/trail/1", "world/trail/2"]
    viewer.close()
    pieces = [strips[f"world/trail/{j}"] for j in range(3)]
    assert sorted(strips) == ["world/trail/0", "world/trail/1", "world/trail/2"]
    # consecutive pieces share their joining point, so the drawn line has no gaps
    np.testing.assert_allclose(np.concatenate([pieces[0]] + [p[1:] for p in pieces[1:]]), xs, atol=1e-7)


class LatchingScript:
    """A keyboard without a terminal: read ``k`` types ``keys[k]`` into a KeyboardMapper; then it quits."""

    name = "latching"

    def __init__(self, keys):
        self.keys, self.mapper, self.reads = list(keys), KeyboardMapper(step=0.25), 0

    def read(self):
        self.mapper.feed(self.keys[self.reads] if self.reads < len(self.keys) else "q")
        self.reads += 1
        return self.mapper.reading()

    def rest(self):
        self.mapper.rest()

    def close(self):
        pass


def test_a_latched_push_does_not_start_the_next_attempt(tmp_path):
    # "a" latches a push towards the goal; after the first success the session rests the device, so the
    # next attempt waits (and the script's end quits it) instead of recording the same push again
    device = LatchingScript(["", "a"] + [""] * 400)
    outcomes = run_session(FakeSim(), FakeTask(), TeachDeviceModel.from_bounds(), device, tmp_path / "l.h5", ENV, n_demos=2, cfg=FAST)
    assert [(o.reason, o.frames > 0) for o in outcomes] == [("success", True), ("quit", False)]
    assert [o.started for o in outcomes] == [True, False]


class Broken:
    """A viewer whose connection is gone: it raises on every frame and at every attempt's end."""

    def __init__(self):
        self.calls = 0

    def start_demo(self, index, start_pose):
        pass

    def log_frame(self, t, x, f_h, goal_distance):
        self.calls += 1
        raise RuntimeError("gRPC has been unable to connect for 6s")

    def end_demo(self, outcome):
        raise RuntimeError("gRPC has been unable to connect for 6s")


def test_a_failing_viewer_loses_no_demonstration(tmp_path, capsys):
    path, broken = tmp_path / "v.h5", Broken()
    status = TerminalStatus(2, live=False)
    outcomes = run_session(
        FakeSim(), FakeTask(), TeachDeviceModel.from_bounds(), FakeDevice(pushing_script(300)), path, ENV,
        n_demos=2, cfg=FAST, viewer=[broken, status],
    )  # fmt: skip
    assert [o.reason for o in outcomes] == ["success", "success"]
    assert load_demos(path).keys == ["demo_0", "demo_1"]
    assert broken.calls == 1  # dropped at its first failure, for the whole session
    assert (status.kept, status.tried) == (2, 2)  # the healthy viewer saw every attempt
    err = capsys.readouterr().err
    assert err.count("viewer Broken failed (RuntimeError: gRPC has been unable to connect") == 1
    assert "recording goes on without it" in err
