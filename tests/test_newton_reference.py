"""The Newton reference of the simulator benchmark returns finite, physically plausible figures."""

import math

import pytest

from warp_assembly.bench.newton_reference import D_LIN, FRAME_DT, PUSH, START_INSIDE, newton_peg_in_hole


def test_xpbd_reference_is_stable_and_slides_at_f_over_d():
    frames = 20
    r = newton_peg_in_hole(2, frames, substeps=2, solver="xpbd", mass_scale=100.0)
    assert r["solver"] == "xpbd" and r["worlds"] == 2 and r["mass_scale"] == 100.0
    assert r["stable"] is True
    assert math.isfinite(r["env_frames_per_s"]) and r["env_frames_per_s"] > 0.0
    # 20 warm-up + 3 timed runs of `frames`, all in free sliding down the 0.1 mm-clearance hole, so the
    # depth is the start depth plus the damped steady velocity f / d times the elapsed time.
    expected = START_INSIDE + PUSH / D_LIN * (20 + 3 * frames) * FRAME_DT
    assert r["final_depth_m"] == pytest.approx(expected, rel=0.05)


def test_explicit_damping_at_real_mass_is_reported_unstable():
    # d_lin * dt / m = 2000 * 0.005 / 0.1 = 100 > 2: the explicit damping force diverges.
    r = newton_peg_in_hole(2, 5, substeps=2, solver="xpbd", mass_scale=1.0)
    assert r["stable"] is False


@pytest.mark.parametrize("kwargs, match", [
    (dict(solver="bullet"), "solver must be one of"),
    (dict(mass_scale=0.0), "mass_scale"),
    (dict(substeps=0), "substeps"),
])
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        newton_peg_in_hole(2, 5, **kwargs)


def test_wall_contact_friction_slows_the_insertion():
    # Pressed onto a wall with 1 N, friction (mu = 0.8) must take speed off the free slide f / d.
    frames = 10
    r = newton_peg_in_hole(2, frames, solver="xpbd", mass_scale=300.0, lateral_force=1.0)
    free = START_INSIDE + PUSH / D_LIN * (20 + 3 * frames) * FRAME_DT
    assert r["stable"] is True
    assert START_INSIDE < r["final_depth_m"] < free - 2.0e-4


def test_mujoco_without_backend_raises_a_clear_error():
    try:
        import mujoco_warp  # noqa: F401
        pytest.skip("mujoco_warp is installed")
    except ImportError:
        pass
    with pytest.raises(RuntimeError, match="mujoco"):
        newton_peg_in_hole(2, 2, solver="mujoco")
