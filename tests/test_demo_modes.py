"""force_modes: finds two groups of people pushing differently from the same situations, and not one."""

from __future__ import annotations

import numpy as np
import pytest

from warp_assembly.demos.dataset import Demo, DemoDataset
from warp_assembly.demos.modes import force_modes


def _dataset(bimodal: bool, demos: int = 80, frames: int = 120, seed: int = 0) -> DemoDataset:
    """Demos along one approach path (small per-demo offsets); half wiggle about +y, half about -y if bimodal."""
    rng = np.random.default_rng(seed)
    out = []
    s = np.linspace(1.0, 0.0, frames)[:, None]
    for i in range(demos):
        pos = s * np.array([0.0, 0.0, 0.05]) + rng.normal(0, 1e-3, 3)
        x = np.concatenate([pos, np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))], axis=1)
        x_dot = np.tile([0.0, 0.0, -0.05, 0.0, 0.0, 0.0], (frames, 1)) + rng.normal(0, 1e-3, (frames, 6))
        f_h = rng.normal(0, 1.0, (frames, 6))
        f_h[:, 2] -= 10.0
        if bimodal:
            f_h[:, 4] += 3.5 if i % 2 else -3.5  # two people: torque about +y or -y, 7 sigma apart
        out.append(Demo(x, x_dot, f_h, np.arange(frames) * 0.01, {"duration_s": frames * 0.01}))
    return DemoDataset(out, {}, {}, [f"demo_{i}" for i in range(demos)])


@pytest.mark.long
@pytest.mark.parametrize("bimodal", [True, False])
def test_two_groups_of_people_are_found_and_one_is_not(bimodal):
    r = force_modes(_dataset(bimodal), queries=40, neighbours=40)
    assert r.null_fraction < 0.15
    if bimodal:
        assert r.bimodal_fraction > 0.8 and r.median_separation > 3.0
        assert r.by_axis["t_y"] == r.bimodal_fraction and max(v for k, v in r.by_axis.items() if k != "t_y") < 0.15
    else:
        assert r.bimodal_fraction < 0.15


def test_too_few_demonstrations_is_a_clear_error():
    with pytest.raises(ValueError, match="more than 30 demonstrations"):
        force_modes(_dataset(False, demos=20), queries=5, neighbours=30)
