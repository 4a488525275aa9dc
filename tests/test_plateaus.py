"""Fig. 5.3's plateaus: stalled time per goal-distance band, first-passage times, the distance curves' CSV."""

from __future__ import annotations

import numpy as np
import pytest

from skill_model.plateaus import first_passage, read_distance_curves, stall_profile, write_distance_curves


def _curve(plateaus_mm: list[tuple[float, float]], dt: float = 0.1, start_mm: float = 35.0, speed_mm_s: float = 5.0):
    """One approach to the goal at ``speed_mm_s`` that rests ``seconds`` at each ``(distance, seconds)``, then stays
    at the goal: (T,) metres every ``dt``."""
    d, out = start_mm, []
    rests = sorted(plateaus_mm, reverse=True)
    while d > 0.3:
        if rests and d <= rests[0][0]:
            out += [rests[0][0]] * int(round(rests[0][1] / dt))
            rests.pop(0)
        out.append(d)
        d -= speed_mm_s * dt
    out += [0.3] * 20
    return 1e-3 * np.array(out)


def test_stall_time_lands_in_the_band_of_each_plateau():
    curves = np.stack([_curve([(11.2, 3.0), (5.1, 1.5)]) for _ in range(4)], axis=1)
    p = stall_profile(curves, 0.1)
    assert p.rollouts == 4
    assert p.peaks()[:2] == [11.0, 5.0]  # bands 10.5-11.5 and 4.5-5.5 mm, the longer rest first
    # each rest counts (rest - window) s at its distance: the lag needs 0.5 s of stillness ahead
    assert p.stalled_s[10] == pytest.approx(3.0 - 0.5 + 0.1, abs=0.11) and p.stalled_s[4] == pytest.approx(1.1, abs=0.11)
    assert p.stalled_s.sum() == pytest.approx(p.stalled_s[10] + p.stalled_s[4])  # moving and at-goal: not stalled


def test_a_steady_approach_never_stalls_and_bad_shapes_are_refused():
    assert stall_profile(_curve([])[:, None], 0.1).stalled_s.sum() == 0.0
    with pytest.raises(ValueError, match=r"\(T, n\)"):
        stall_profile(np.zeros(10), 0.1)
    with pytest.raises(ValueError, match="window_s"):
        stall_profile(np.zeros((10, 2)), 0.1, window_s=0.05)


def test_distance_curves_round_trip(tmp_path):
    curves = np.stack([_curve([(11.2, 1.0)]), _curve([(5.1, 2.0)])[: len(_curve([(11.2, 1.0)]))]], axis=1)
    path = write_distance_curves(tmp_path / "distance_curve.csv", curves, 0.1)
    back, dt = read_distance_curves(path)
    assert dt == pytest.approx(0.1) and back.shape == curves.shape
    np.testing.assert_allclose(back, curves, atol=1e-7)
    (tmp_path / "bad.csv").write_text("rollout,x\n0,1\n")
    with pytest.raises(ValueError, match="not a distance_curve.csv"):
        read_distance_curves(tmp_path / "bad.csv")


def test_first_passage_times_follow_the_rests_and_count_the_rollouts_that_never_arrive():
    """A rest of 3 s at 11.2 mm delays every later threshold by 3 s, not the 20 mm one; a rollout that never
    gets within 2 mm counts as the latest, so two of three arriving still give a median, one of three none."""
    fast, slow = _curve([]), _curve([(11.2, 3.0)])
    T = len(slow)
    stuck = 1e-3 * np.full(T, 4.0)  # stays at 4 mm
    curves = np.stack([np.pad(fast, (0, T - len(fast)), mode="edge"), slow, stuck], axis=1)
    p = first_passage(curves, 0.1)
    t_fast_5 = 0.1 * int(np.argmax(fast * 1e3 <= 5.0))
    assert p["20mm"]["reached"] == 1.0 and p["20mm"]["median_s"] == pytest.approx(3.0)  # 15 mm at 5 mm/s, both
    assert p["5mm"]["reached"] == 1.0 and p["5mm"]["median_s"] == pytest.approx(t_fast_5)
    assert p["2mm"]["reached"] == pytest.approx(2 / 3)
    assert p["2mm"]["median_s"] == pytest.approx(0.1 * int(np.argmax(slow * 1e3 <= 2.0)))  # the slower arrival
    assert first_passage(curves[:, 1:], 0.1)["2mm"]["median_s"] is None  # one of two: no median
    with pytest.raises(ValueError, match=r"\(T, n\)"):
        first_passage(np.zeros(5), 0.1)
