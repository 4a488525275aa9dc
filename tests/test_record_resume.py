"""warp_assembly.demos.resume: a relaunched session finds its own stored demos, skips them checked, refuses others."""

from __future__ import annotations

import numpy as np
import pytest

from warp_assembly.demos import RecordConfig
from warp_assembly.demos.dataset import DatasetError, Demo, make_env_args, write_demos
from warp_assembly.demos.resume import skip_stored, stored_session
from warp_assembly.tasks.library import make_task


def _demo(trial: int, session: str | None, seed: int = 3, task: str = "toy") -> Demo:
    rng = np.random.default_rng(trial)
    x = np.zeros((5, 7))
    x[:, 3] = 1.0
    x[:, :3] = rng.normal(size=(5, 3))
    meta = {"task": task, "start_pose": x[0], "seed": seed, "success": True, "trial": trial}
    if session is not None:
        meta["session"] = session
    return Demo(x=x, x_dot=rng.normal(size=(5, 6)), f_h=rng.normal(size=(5, 6)), t=np.arange(5) * 0.01, meta=meta)


def test_the_session_key_names_the_settings_not_the_progress_bar():
    task = make_task("toy_brick")
    base = RecordConfig().session_key(task)
    assert RecordConfig(progress=False).session_key(task) == base
    assert len({base, RecordConfig(seed=1).session_key(task), RecordConfig(num_worlds=65).session_key(task),
                RecordConfig(drain=False).session_key(task), RecordConfig(num_demos=65).session_key(task)}) == 5


def test_stored_session_finds_its_own_demos_and_refuses_a_repeat_of_its_seed(tmp_path):
    path = tmp_path / "d.hdf5"
    assert stored_session(path, "toy", "aaa", 3, 4) == []  # nothing recorded yet
    write_demos(path, [_demo(0, "aaa"), _demo(1, "aaa"), _demo(0, "bbb", seed=7)], make_env_args("toy", {}))
    assert [d.meta["trial"] for d in stored_session(path, "toy", "aaa", 3, 4)] == [0, 1]
    assert stored_session(path, "toy", "ccc", 5, 4) == []  # another seed: appending is fine
    with pytest.raises(DatasetError, match="recorded with seed=7 under other settings .session bbb; this one is ccc"):
        stored_session(path, "toy", "ccc", 7, 4)
    with pytest.raises(DatasetError, match="more than once"):
        stored_session(path, "toy", "aaa", 3, 1)
    legacy = tmp_path / "legacy.hdf5"  # recorded before demos named their session
    write_demos(legacy, [_demo(0, None)], make_env_args("toy", {}))
    with pytest.raises(DatasetError, match="session unnamed"):
        stored_session(legacy, "toy", "aaa", 3, 4)


def test_skip_stored_drops_the_stored_prefix_checked_and_passes_the_rest():
    stored = [_demo(0, "aaa"), _demo(1, "aaa")]
    got = []
    sink = skip_stored(stored, got.extend)
    sink([_demo(0, "aaa")])
    sink([_demo(1, "aaa"), _demo(2, "aaa")])
    sink([_demo(3, "aaa")])
    assert [d.meta["trial"] for d in got] == [2, 3]
    other = _demo(1, "aaa")
    other.f_h[2, 0] += 1e-9  # recorded elsewhere: not the same session any more
    sink = skip_stored(stored, got.extend)
    sink([_demo(0, "aaa")])
    with pytest.raises(DatasetError, match="differs from the one stored"):
        sink([other])
