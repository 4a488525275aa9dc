"""The satellite module's intent plan (thesis 5.3.1): scripted operators assemble the 400 mm cube from
goal-uncertainty starts (+-5 cm, 10 deg around the pre-insertion pose), and the demos are valid."""

from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from assembly_common.pose import quat_angle
from warp_assembly.demos import OperatorFamily, RecordConfig, plan_for_task, record_demos
from warp_assembly.demos.dataset import load_demos, make_env_args, write_demos
from warp_assembly.tasks.library import make_task

ROOT = Path(__file__).resolve().parents[1]


def _family(name: str) -> OperatorFamily:
    fam = OmegaConf.load(ROOT / "configs/operator/default.yaml")
    if name != "default":
        over = OmegaConf.load(ROOT / f"configs/operator/{name}.yaml")
        over.pop("defaults", None)
        fam = OmegaConf.merge(fam, over)
    return OperatorFamily(**OmegaConf.to_container(fam))


@pytest.fixture(scope="module")
def uncertain_task():
    cfg = OmegaConf.load(ROOT / "configs/task/satellite_cube_uncertain.yaml")
    return make_task(cfg.name, **OmegaConf.to_container(cfg.kwargs))


def test_uncertain_preset_widens_only_the_start(uncertain_task):
    plain = make_task("satellite_cube")
    assert uncertain_task.sim_params == plain.sim_params and uncertain_task.force_limit == plain.force_limit
    x0 = uncertain_task.sample_start_poses(256, torch.Generator().manual_seed(0))
    off = x0[:, :3] - torch.tensor([0.5, 0.0, 0.0])
    assert off.abs().max() <= 0.05 + 1e-6 and off.abs().amax(0).min() > 0.045  # fills the +-5 cm box
    ang = quat_angle(x0[:, 3:])
    assert ang.max() <= np.radians(14.2) and ang.max() > np.radians(10.0)
    assert plan_for_task(uncertain_task).names == ("line_up", "enter", "plates", "seat")


@pytest.mark.long
def test_hasty_operators_assemble_the_cube_from_uncertain_starts(uncertain_task, tmp_path):
    cfg = RecordConfig(num_demos=4, num_worlds=4, num_operators=4, max_duration_s=40.0, seed=5, progress=False,
                       family=_family("hasty"))
    demos, stats = record_demos(uncertain_task, cfg)
    assert len(demos) == 4 and stats.timeouts == 0 and stats.unstable == 0  # each of the first 4 trials succeeds
    p = uncertain_task.sim_params
    for d in demos:
        assert np.abs(d.x[0, :3] - [0.5, 0.0, 0.0]).max() <= 0.05 + 1e-6
        assert np.linalg.norm(d.x[-1, :3]) <= p.success_tolerance
        assert float(quat_angle(torch.as_tensor(d.x[-1:, 3:]))[0]) <= p.success_angle
        assert np.abs(d.f_h[:, :3]).max() <= uncertain_task.force_limit + 1e-3
        assert np.abs(d.f_h[:, 3:]).max() <= uncertain_task.torque_limit + 1e-4
        np.testing.assert_array_equal(d.f_h[-1], 0.0)
        np.testing.assert_allclose(np.diff(d.t), p.frame_dt, atol=1e-9)
        assert np.isfinite(d.x).all() and np.isfinite(d.f_h).all()
    path = tmp_path / "sat.hdf5"
    write_demos(path, demos, make_env_args(uncertain_task.name, p.to_dict()), append=False, valid_fraction=0.25, seed=0)
    ds = load_demos(path)
    assert len(ds) == 4 and ds.env_args["env_name"] == "satellite_cube"
    np.testing.assert_allclose(ds.demos[0].f_h, demos[0].f_h)
