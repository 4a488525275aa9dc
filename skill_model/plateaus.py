"""Where rollouts stall on their way to the goal: the plateaus of Fig. 5.3.

The thesis reads two plateaus off one successful execution's goal distance ("slightly over 10 mm" and "around
5 mm", section 5.1.2): spots where the part jams and the skill has to work it free. Here the same reading is made
over many rollouts: every ``dt`` s sample of a goal-distance curve counts as stalled when the distance changes by
less than ``still_mm`` over the next ``window_s`` (and the part is not at the goal), and the stalled time is summed
per distance band. The curves are evaluate's ``distance_curve`` (:class:`skill_model.evaluation.EvalResult`),
written by ``eval.curves=true`` as ``distance_curve.csv``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from assembly_common.plotting import pyplot, save_figure
from assembly_common.results import write_csv


@dataclass
class StallProfile:
    """Stalled time per goal-distance band: ``edges_mm`` (B + 1,), ``stalled_s`` (B,) mean seconds per rollout."""

    edges_mm: np.ndarray
    stalled_s: np.ndarray
    rollouts: int

    def peaks(self) -> list[float]:
        """Centres [mm] of the bands whose stalled time exceeds both neighbours' (the plateaus), most stalled first."""
        s = self.stalled_s
        padded = np.concatenate([[-np.inf], s, [-np.inf]])
        idx = [i for i in range(len(s)) if s[i] > 0 and padded[i + 1] > padded[i] and padded[i + 1] > padded[i + 2]]
        centres = 0.5 * (self.edges_mm[:-1] + self.edges_mm[1:])
        return [float(centres[i]) for i in sorted(idx, key=lambda i: -s[i])]


def stall_profile(distance_m: np.ndarray, dt_s: float, window_s: float = 0.5, still_mm: float = 0.2,
                  goal_mm: float = 0.5, edges_mm: np.ndarray | None = None) -> StallProfile:
    """Time the rollouts spend stalled, per goal-distance band.

    distance_m: (T, n) goal distance [m] every ``dt_s`` s (frozen after success); a sample is stalled when the
    distance moves less than ``still_mm`` over the next ``window_s`` s while it is above ``goal_mm``. Bands:
    ``edges_mm`` (default 1 mm wide from 0.5 to 40.5 mm). Returns the mean stalled seconds per rollout and band.
    """
    d = np.asarray(distance_m, dtype=np.float64) * 1e3
    if d.ndim != 2 or d.shape[0] < 2:
        raise ValueError(f"distance_m must be (T, n) with T >= 2 samples, got shape {d.shape}")
    if not dt_s > 0 or not window_s >= dt_s:
        raise ValueError(f"need dt_s > 0 and window_s >= dt_s, got dt_s={dt_s}, window_s={window_s}")
    edges = np.arange(0.5, 41.0, 1.0) if edges_mm is None else np.asarray(edges_mm, dtype=np.float64)
    lag = min(int(round(window_s / dt_s)), d.shape[0] - 1)
    now, later = d[:-lag], d[lag:]
    stalled = (np.abs(later - now) < still_mm) & (now > goal_mm) & np.isfinite(now) & np.isfinite(later)
    counts, _ = np.histogram(now[stalled], bins=edges)
    return StallProfile(edges, counts * dt_s / d.shape[1], d.shape[1])


#: goal distances [mm] whose first-passage times :func:`first_passage` reports (docs/imitation_fidelity.md, sec. 2)
PASSAGE_MM = (20.0, 10.0, 5.0, 2.0)


def first_passage(distance_m: np.ndarray, dt_s: float, thresholds_mm=PASSAGE_MM) -> dict[str, dict]:
    """When the rollouts first come within each distance of the goal: where a slow skill loses its time.

    distance_m: (T, n) goal distance [m] every ``dt_s`` s. Returns per threshold (``"20mm"``, ...) the share of
    rollouts that got that close (``reached``) and the median first-passage time [s] over *all* rollouts, a
    rollout that never got there counting as later than any (``median_s``: ``None`` unless more than half did).
    """
    d = np.asarray(distance_m, dtype=np.float64) * 1e3
    if d.ndim != 2 or d.shape[0] < 1 or d.shape[1] < 1:
        raise ValueError(f"distance_m must be (T, n) with T, n >= 1, got shape {d.shape}")
    out = {}
    for mm in thresholds_mm:
        within = d <= mm
        reached = within.any(axis=0)
        t = np.where(reached, within.argmax(axis=0) * dt_s, np.inf)
        median = float(np.median(t))
        out[f"{mm:g}mm"] = {"reached": float(reached.mean()), "median_s": median if np.isfinite(median) else None}
    return out


def write_distance_curves(path: Path, distance_m: np.ndarray, dt_s: float) -> Path:
    """``distance_m`` (T, n) [m] as a CSV: ``time_s`` then one column of mm per rollout."""
    d = np.asarray(distance_m)
    rows = [[round(i * dt_s, 6), *np.round(1e3 * d[i], 4).tolist()] for i in range(d.shape[0])]
    write_csv(path, ["time_s", *[f"rollout_{j}_mm" for j in range(d.shape[1])]], rows)
    return Path(path)


def read_distance_curves(path: Path) -> tuple[np.ndarray, float]:
    """The (T, n) distances [m] and the sample interval [s] of :func:`write_distance_curves`' file."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if len(rows) < 3 or rows[0][0] != "time_s":
        raise ValueError(f"{path}: not a distance_curve.csv (a time_s column and at least two samples expected)")
    data = np.array(rows[1:], dtype=np.float64)
    return 1e-3 * data[:, 1:], float(data[1, 0] - data[0, 0])


def plot_stall_profile(profiles: dict[str, StallProfile], marks_mm: list[float], title: str, path: Path) -> Path:
    """Stalled time per distance band, one line per entry of ``profiles``; ``marks_mm``: the thesis' plateaus."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for name, p in profiles.items():
        ax.step(p.edges_mm[:-1], p.stalled_s, where="post", label=f"{name} ({p.rollouts} rollouts)")
    for m in marks_mm:
        ax.axvline(m, color="0.5", ls="--", lw=0.8)
    ax.set_xlabel("distance to goal [mm]")
    ax.set_ylabel("stalled time per rollout [s]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    return save_figure(fig, path, dpi=110)
