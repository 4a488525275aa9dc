"""Random training subsequences of length N + 2 from random demonstrations (section 3.3.3, Fig. 3.16)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skill_model.features import ROW_WIDTH, WRENCH_DIM, DemoLike, demo_starts, pair_rows, stack_demos


class SubsequenceSampler:
    """Draws batches ``(inputs (B, N+1, F), labels (B, 6))`` by index arithmetic over one concatenated array.

    A sample picks a demonstration uniformly, then a pivot ``t`` uniformly among those with a full history
    ``t - N·s ≥ 0`` and a successor ``t + s < T`` (``s`` = ``stride``); its inputs are the rows
    ``t - N·s, …, t`` and its label the wrench at ``t + s`` (eq. 3.9). ``rows`` are the already
    standardised and column-selected inputs ``(ΣT, F)``, ``labels`` the standardised wrenches ``(ΣT, 6)``.
    The numpy ``Generator`` is owned by the sampler; :attr:`rng_state` saves and restores it for resuming.
    """

    def __init__(
        self, rows: np.ndarray, labels: np.ndarray, lengths: np.ndarray, memory: int, seed: int, stride: int = 1
    ):
        if memory < 0 or stride < 1:
            raise ValueError(f"memory N must be >= 0 and stride >= 1; got N={memory}, stride={stride}")
        lengths = np.asarray(lengths, dtype=np.int64)
        if rows.shape[0] != lengths.sum() or labels.shape != (rows.shape[0], WRENCH_DIM):
            raise ValueError(
                f"rows {rows.shape} and labels {labels.shape} must have ΣT = {int(lengths.sum())} rows (labels 6 wide)"
            )
        self.memory, self.stride = memory, stride
        span = (memory + 1) * stride
        n_valid = lengths - span
        keep = n_valid > 0
        if not keep.any():
            raise ValueError(
                f"no demonstration is long enough for N = {memory} at stride {stride} "
                f"(needs more than {span} steps; the longest has {int(lengths.max())})"
            )
        starts = demo_starts(lengths)
        # first valid pivot of each usable demonstration, and how many follow it
        self._first = (starts + memory * stride)[keep]
        self._count = n_valid[keep]
        self.n_demos_used = int(keep.sum())
        self._rows = np.ascontiguousarray(rows, dtype=np.float32)
        self._labels = np.ascontiguousarray(labels, dtype=np.float32)
        self._offsets = np.arange(-memory, 1, dtype=np.int64) * stride
        self._rng = np.random.default_rng(seed)

    @classmethod
    def from_demos(
        cls, demos: Sequence[DemoLike], to_inputs, to_labels, memory: int, seed: int, stride: int = 1,
        start_padding: int = 0, wrench_pairing: str = "same_frame",
    ) -> SubsequenceSampler:
        """Build from demonstrations; ``to_inputs (ΣT, 19) -> (ΣT, F)`` and ``to_labels (ΣT, 6) -> (ΣT, 6)``
        standardise (and select) in numpy. ``start_padding`` network steps of rest rows go before each demo
        (:func:`pad_starts`), at most ``memory``: then pivots start ``(memory - start_padding) · stride`` steps
        into each demo, and every label is still a recorded wrench. ``wrench_pairing`` picks which wrench each
        input row pairs with its state (:func:`skill_model.features.pair_rows`); the labels and pivots are the
        same either way."""
        if not 0 <= start_padding <= memory:
            raise ValueError(f"start_padding must lie in [0, memory N = {memory}] network steps; got {start_padding}")
        rows, lengths = pad_starts(*stack_demos(demos), start_padding * stride)
        inputs = pair_rows(rows, lengths, stride, wrench_pairing)
        return cls(to_inputs(inputs), to_labels(rows[:, -WRENCH_DIM:]), lengths, memory, seed, stride)

    def pivots(self, batch_size: int) -> np.ndarray:
        """Random pivot rows ``(batch_size,)`` into the concatenated array."""
        demo = self._rng.integers(0, self.n_demos_used, size=batch_size)
        return self._first[demo] + (self._rng.random(batch_size) * self._count[demo]).astype(np.int64)

    def gather(self, pivots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inputs ``(B, N+1, F)`` ending at ``pivots (B,)`` and the labels ``(B, 6)`` one stride later."""
        return self._rows[pivots[:, None] + self._offsets], self._labels[pivots + self.stride]

    def sample(self, batch_size: int) -> tuple[np.ndarray, np.ndarray]:
        """One random batch, see :meth:`gather`."""
        return self.gather(self.pivots(batch_size))

    @property
    def rng_state(self) -> dict:
        """The numpy bit-generator state (a plain dict, picklable)."""
        return self._rng.bit_generator.state

    @rng_state.setter
    def rng_state(self, state: dict) -> None:
        self._rng.bit_generator.state = state


def pad_starts(rows: np.ndarray, lengths: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated demos ``rows (ΣT, 19)``, ``lengths (D,)`` with ``count`` rest rows before each demo (its
    first pose, zero twist, zero wrench): ``(rows (ΣT + D·count, 19), lengths + count)``."""
    if count == 0:
        return rows, lengths
    at = np.repeat(demo_starts(lengths), count)  # each demo's first row, count times
    rest = np.zeros((len(at), ROW_WIDTH), dtype=rows.dtype)
    rest[:, :7] = rows[at, :7]
    return np.insert(rows, at, rest, axis=0), lengths + count
