"""Per-step input features and labels of the skill model (thesis eq. 3.8–3.9).

A demonstration step holds the pose ``x`` (7: ``[x, y, z, qw, qx, qy, qz]``), the twist ``x_dot``
(6: ``[v, ω]``) and the human wrench ``f_h`` (6: ``[f, τ]``). The network input is
``x̂_t = [x_t, x_dot_t, f_h_t]`` (eq. 3.8), optionally reduced to a subset for the ablation of section
5.1.5, and the label is the next wrench ``ŷ_t = f_h_{t+1}`` (eq. 3.9).

A recorded ``f_h_t`` is the wrench applied during ``[t, t + dt)``, after ``x_t`` was observed. In closed loop a
skill observes ``x_t`` together with the wrench it applied *before* ``t``, its own previous output
(:meth:`skill_model.policy.SkillPolicy.act`). :func:`pair_rows` gives the training rows either way
(``WRENCH_PAIRINGS``): ``"same_frame"`` (eq. 3.8 on the recorded frames, the default the shipped skills were
trained with) or ``"previous_step"`` (the closed loop's pairing, docs/skill_model.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

#: Width of each raw feature block, in the order of eq. (3.8).
FEATURE_WIDTHS: dict[str, int] = {"x": 7, "x_dot": 6, "f_h": 6}
#: Width of the full row ``[x, x_dot, f_h]`` (19).
ROW_WIDTH = sum(FEATURE_WIDTHS.values())
#: The feature subsets studied in section 5.1.5.
FEATURE_SETS: tuple[str, ...] = ("x", "x_dot", "x,x_dot", "x,x_dot,f_h")
#: Dimension c of the predicted wrench.
WRENCH_DIM = 6
#: Width of the state ``[x, x_dot]`` at the front of a row (13).
STATE_WIDTH = ROW_WIDTH - WRENCH_DIM
#: Which wrench a training row pairs with its state (:func:`pair_rows`).
WRENCH_PAIRINGS: tuple[str, ...] = ("same_frame", "previous_step")


class DemoLike(Protocol):
    """Anything with the arrays of ``warp_assembly.demos.dataset.Demo``: ``x (T, 7)``, ``x_dot (T, 6)``, ``f_h (T, 6)``."""

    x: np.ndarray
    x_dot: np.ndarray
    f_h: np.ndarray


def parse_features(features: str | Sequence[str]) -> tuple[str, ...]:
    """Normalise a feature selection such as ``"x,x_dot"`` or ``["x", "x_dot"]`` to a tuple in eq. (3.8) order."""
    names = [f.strip() for f in features.split(",")] if isinstance(features, str) else [str(f) for f in features]
    unknown = [n for n in names if n not in FEATURE_WIDTHS]
    if unknown or not names or len(set(names)) != len(names):
        raise ValueError(
            f"features must be a non-empty, duplicate-free selection of {list(FEATURE_WIDTHS)}; got {features!r}"
        )
    return tuple(n for n in FEATURE_WIDTHS if n in names)


def feature_columns(features: Sequence[str]) -> np.ndarray:
    """Column indices of the selected blocks inside the full 19-wide row ``[x, x_dot, f_h]``."""
    cols, start = [], 0
    for name, width in FEATURE_WIDTHS.items():
        if name in features:
            cols.extend(range(start, start + width))
        start += width
    return np.asarray(cols, dtype=np.int64)


def n_inputs(features: Sequence[str]) -> int:
    """Input width of the network for a feature selection (19 for the full ``x,x_dot,f_h``)."""
    return sum(FEATURE_WIDTHS[f] for f in features)


def demo_arrays(demo: DemoLike, index: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Validate one demonstration and return ``(rows (T, 19), f_h (T, 6))`` as float64.

    ``rows`` is the full ``[x, x_dot, f_h]`` per step; ``index`` only labels error messages.
    Raises ``ValueError`` for missing arrays, wrong shapes, mismatched lengths or non-finite values.
    """
    blocks = []
    length = None
    for name, width in FEATURE_WIDTHS.items():
        if not hasattr(demo, name):
            raise ValueError(f"demo {index}: expected an attribute {name!r} of shape (T, {width}); it has none")
        arr = np.asarray(getattr(demo, name), dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != width:
            raise ValueError(f"demo {index}: {name} must have shape (T, {width}); got {arr.shape}")
        if length is None:
            length = arr.shape[0]
        elif arr.shape[0] != length:
            raise ValueError(f"demo {index}: {name} has {arr.shape[0]} steps but x has {length}")
        bad = ~np.isfinite(arr)
        if bad.any():
            step, col = np.argwhere(bad)[0]
            raise ValueError(
                f"demo {index}: {name} contains {int(bad.sum())} non-finite values (first at step {step}, column {col})"
            )
        blocks.append(arr)
    rows = np.concatenate(blocks, axis=1)
    return rows, rows[:, -WRENCH_DIM:]


def demo_starts(lengths: np.ndarray) -> np.ndarray:
    """The first row of each demonstration ``(D,)`` in the concatenation of demos of ``lengths (D,)`` steps."""
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


def stack_demos(demos: Sequence[DemoLike]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate validated demonstrations: ``(rows (ΣT, 19), lengths (D,))``."""
    if len(demos) == 0:
        raise ValueError("expected at least one demonstration; got an empty sequence")
    arrays = [demo_arrays(d, i)[0] for i, d in enumerate(demos)]
    lengths = np.asarray([a.shape[0] for a in arrays], dtype=np.int64)
    return np.concatenate(arrays, axis=0), lengths


def pair_rows(rows: np.ndarray, lengths: np.ndarray, stride: int, pairing: str) -> np.ndarray:
    """The network-input rows ``(ΣT, 19)`` of concatenated demos ``rows (ΣT, 19)``, ``lengths (D,)`` for a wrench pairing.

    A training sample with pivot ``t`` reads the rows ``t - N·s, …, t`` and is labelled with ``f_h_{t+s}``
    (``s`` = ``stride``, :class:`skill_model.sampler.SubsequenceSampler`).

    - ``"same_frame"``: the rows as recorded, ``[x_t, x_dot_t, f_h_t]``: the state is paired with the wrench
      applied *after* it was observed, and the last input state is ``s`` frames older than the label.
    - ``"previous_step"``: row ``t`` is ``[x_{t+s}, x_dot_{t+s}, f_h_t]``: each state with the wrench of the
      network step before it, and the last input state is the one the label is chosen in — the closed loop's
      pairing, where the skill sees ``x_t`` and the wrench it has held since its previous tick ``t - s``.
      The last ``s`` rows of each demo have no state ``s`` frames later; they repeat the demo's last state and
      are never a sample's input (a pivot needs its label ``s`` frames later inside the demo).
    """
    if pairing not in WRENCH_PAIRINGS:
        raise ValueError(f"wrench pairing must be one of {WRENCH_PAIRINGS}; got {pairing!r}")
    if pairing == "same_frame":
        return rows
    lengths = np.asarray(lengths, dtype=np.int64)
    last = np.repeat(demo_starts(lengths) + lengths - 1, lengths)  # each row's demo's last row
    src = np.minimum(np.arange(rows.shape[0], dtype=np.int64) + stride, last)
    out = rows.copy()
    out[:, :STATE_WIDTH] = rows[src, :STATE_WIDTH]
    return out
