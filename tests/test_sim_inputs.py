"""Bad input to the simulator and the task builders fails with a clear message."""

import pytest
import torch

from warp_assembly.sim import AssemblySim, SimParams
from warp_assembly.tasks.library import make_task


@pytest.fixture(scope="module")
def sim():
    return AssemblySim(make_task("peg_in_hole"), 4)


def test_wrong_wrench_shape(sim):
    with pytest.raises(ValueError, match=r"f_h must have shape \(4, 6\), got \(4, 7\)"):
        sim.step(torch.zeros(4, 7))


def test_integer_wrench(sim):
    with pytest.raises(TypeError, match="floating-point"):
        sim.step(torch.zeros(4, 6, dtype=torch.int64))


def test_nan_wrench_names_the_world_in_raise_mode():
    sim = AssemblySim(make_task("peg_in_hole"), 4, nonfinite_input="raise")
    f = torch.zeros(4, 6)
    f[2, 3] = float("inf")
    with pytest.raises(ValueError, match=r"NaN/inf for worlds \[2\]"):
        sim.step(f)


def test_non_unit_quaternion(sim):
    x = torch.tensor([[0, 0, 0.05, 1, 0, 0, 0]] * 4, dtype=torch.float32)
    x[1, 3:] = torch.tensor([2.0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"unit .*worlds \[1\]"):
        sim.reset(x)


def test_reset_subset_shape_and_indices(sim):
    with pytest.raises(ValueError, match=r"start_poses must have shape \(2, 7\)"):
        sim.reset(torch.zeros(3, 7), worlds=[0, 1])
    with pytest.raises(IndexError, match=r"\[0, 4\)"):
        sim.reset(torch.tensor([[0, 0, 0.05, 1, 0, 0, 0.0]]), worlds=[7])


@pytest.mark.parametrize("clearance", [0.0, -1e-4])
def test_non_positive_clearance(clearance):
    with pytest.raises(ValueError, match="clearance must be > 0"):
        make_task("peg_in_hole", size=None, clearance=clearance)


def test_unknown_task_and_size():
    with pytest.raises(ValueError, match="unknown task 'gear'"):
        make_task("gear")
    with pytest.raises(ValueError, match="unknown IndustReal size"):
        make_task("peg_in_hole", size="9mm")


def test_unreadable_and_missing_mesh(tmp_path):
    bad = tmp_path / "broken.stl"
    bad.write_bytes(b"solid nothing\nthis is not an stl\n")
    with pytest.raises(ValueError, match="broken.stl"):
        make_task("mesh_pair", passive_mesh=str(bad), active_mesh=str(bad))
    with pytest.raises(FileNotFoundError, match="nope.stl"):
        make_task("mesh_pair", passive_mesh=str(tmp_path / "nope.stl"), active_mesh=str(bad))


def test_bad_sim_params():
    with pytest.raises(ValueError, match="SimParams.k_p must be a finite value > 0"):
        SimParams(k_p=0.0)
    with pytest.raises(ValueError, match="SimParams.mu must be finite and >= 0"):
        SimParams(mu=-0.1)
    with pytest.raises(ValueError, match="substeps"):
        SimParams(substeps=0)


def test_status_labels_are_the_reported_names():
    """Reports and JSON keep the names they had as ``STATUS_NAMES`` (codes and strings both frozen)."""
    from warp_assembly.sim import Status, status_name

    names = {0: "ok", 1: "nonfinite_input", 2: "nonfinite_state", 3: "penetration", 4: "speed", 5: "coupling",
             6: "parked", 7: "depth_jump", 8: "wrench_out_of_range"}
    assert {int(s): s.label for s in Status} == names
    assert all(status_name(code) == name for code, name in names.items())
    assert Status.from_label("parked") is Status.PARKED
    with pytest.raises(ValueError, match="unknown status 'tired'"):
        Status.from_label("tired")
