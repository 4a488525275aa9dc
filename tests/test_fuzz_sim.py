"""Fuzzing the simulator in CI's long tier: 256 worlds x 125 frames per task (2.6e5 env-substeps over the four
tasks) without a non-finite value escaping or one world influencing another, every kind of bad input reached
(warp_assembly.fuzz; the long run, 1e6 and more, is scripts/fuzz_sim.py, docs/simulator.md)."""

import types

import pytest
import torch

from warp_assembly.fuzz import FuzzFailure, _check_finite, fuzz_task, task_from_config

TASKS = ["peg_in_hole", "toy_brick", "satellite_cube", "mesh_pair"]
WORLDS, FRAMES = 256, 125  # x 2 substeps = 64 000 env-substeps per task


@pytest.mark.long
@pytest.mark.parametrize("name", TASKS)
def test_fuzz_task(name):
    rep = fuzz_task(task_from_config(name), WORLDS, FRAMES, seed=TASKS.index(name), threads=2)
    assert rep.substeps == WORLDS * FRAMES * 2
    # the fuzzer really reached every kind of bad input (else it proves little)
    assert rep.nan_injections > 0 and rep.flagged.get("nonfinite_input", 0) > 0
    assert rep.flagged.get("wrench_out_of_range", 0) > 0 and rep.resets > 0
    # and most worlds were running, not frozen, most of the time
    assert sum(rep.flagged.values()) < 0.8 * (WORLDS + rep.resets)


def test_escape_check_catches_a_nan():
    s = types.SimpleNamespace(x=torch.zeros(4, 7), x_dot=torch.zeros(4, 6), contact_wrench=torch.zeros(4, 6),
                              max_depth=torch.zeros(4))
    _check_finite(s, "t", 0)
    s.contact_wrench[2, 1] = float("nan")
    with pytest.raises(FuzzFailure, match=r"non-finite contact_wrench escaped in worlds \[2\] at frame 7"):
        _check_finite(s, "t", 7)
