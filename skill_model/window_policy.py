"""The skill run on the windows it was trained on, instead of with its state carried from the rollout's start.

Training feeds the encoder windows of ``N + 1`` network steps from a zero state (section 3.3.3); the thesis runs
the recurrent skill with its state carried through the whole execution (only the next input is needed, section
3.3.2), so after ``t`` seconds the state has seen ``t / s`` steps — fewer than a training window early on and
ever more afterwards. :class:`WindowedSkillPolicy` re-encodes each world's last ``W`` network-step rows from a
zero state at every prediction, which for ``W = N + 1`` is exactly a training sample (held-out losses of both:
:func:`skill_model.shared_samples.carried_losses` and :func:`~skill_model.shared_samples.pivot_losses`).
"""

from __future__ import annotations

import os

import torch

from skill_model.checkpoint import load_checkpoint
from skill_model.model import SkillModel
from skill_model.policy import SkillPolicy


def resolve_window(window: int | str | None, checkpoint: str | os.PathLike | None, key: str = "window") -> int | None:
    """A configured window as a number of predictions: ``None`` (the state carried, the thesis), a positive int, or
    ``"trained"``: the checkpoint's training memory N + 1, its training windows. ``key`` names the setting in errors.
    """
    if window is None:
        return None
    if str(window) == "trained":
        memory = (load_checkpoint(checkpoint).get("train_config") or {}).get("memory") if checkpoint else None
        if memory is None:
            raise ValueError(f"{key}=trained needs the checkpoint's training memory N; {checkpoint} records none "
                             f"(give {key} a number of predictions)")
        return int(memory) + 1
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"{key} must be null, trained or a positive number of predictions; got {window!r}")
    return window


class WindowedSkillPolicy(SkillPolicy):
    """:class:`SkillPolicy` whose every prediction encodes the world's last ``window`` network-step rows afresh.

    Rows enter a world's window only at its prediction ticks (every ``hold`` frames), so with ``hold`` equal to the
    model's stride the window spans ``window · stride`` frames, as in training. Until a world has seen ``window``
    ticks since its reset, its shorter history is encoded (the first prediction sees one row). A model trained with
    ``start_padding`` P had P rest rows before each demo: a fresh world's window starts with P rest rows at its pose
    (zero twist and wrench), so its first windows are the training's first windows of a demo. Costs ``window``
    encoder steps per prediction instead of one, and one device sync per tick while some window is not full.
    """

    def __init__(self, model: SkillModel, num_worlds: int, window: int, **kwargs):
        if window < 1:
            raise ValueError(f"window must be at least 1 network step; got {window}")
        super().__init__(model, num_worlds, **kwargs)
        self.window = int(window)
        self._rows_seen = torch.zeros(num_worlds, self.window, model.config.n_inputs, device=self.device)
        self._count = torch.zeros(num_worlds, dtype=torch.long, device=self.device)

    def reset(self, mask: torch.Tensor | None = None) -> None:
        super().reset(mask)  # validates the mask
        if mask is None:
            self._rows_seen = torch.zeros_like(self._rows_seen)
            self._count = torch.zeros_like(self._count)
            return
        mask = mask.to(self.device)
        self._rows_seen = torch.where(mask[:, None, None], 0.0, self._rows_seen)
        self._count = torch.where(mask, 0, self._count)

    def _predict(self, rows: torch.Tensor, due: torch.Tensor):
        """Each world's window with this tick's row appended (for ``due`` worlds), encoded from a zero state."""
        z = self.model.standardise_inputs(rows)
        seen, count = self._rows_seen, self._count
        pad = min(self.model.config.start_padding, self.window - 1)
        if pad > 0:  # fresh worlds: rest rows at their pose fill the window first, as in training
            fresh = due & (count == 0)
            seen = torch.where(fresh[:, None, None], self.model.standardise_inputs(self._rest_rows(rows))[:, None], seen)
            count = torch.where(fresh, pad, count)
        shifted = torch.cat([seen[:, 1:], z[:, None]], dim=1)
        windows = torch.where(due[:, None, None], shifted, seen)
        count = torch.where(due, (count + 1).clamp(max=self.window), count)
        if bool((count == self.window).all()):
            encoding, _ = self.model.encode(windows)
        else:  # rows before a world's first one are skipped by holding its state at zero through them
            state, first = self._initial, self.window - count
            for j in range(self.window):
                encoding, stepped = self.model.encode(windows[:, j : j + 1], state)
                state = self._merge(first <= j, stepped, self._initial) if stepped is not None else None
        return self.model.head(encoding), (windows, count)

    def _commit(self, take: torch.Tensor, state) -> None:
        windows, count = state
        self._rows_seen = torch.where(take[:, None, None], windows, self._rows_seen)
        self._count = torch.where(take, count, self._count)
