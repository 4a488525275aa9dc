"""A skill run on its previous tick's state: the closed loop that matches ``same_frame`` training.

A ``same_frame`` skill (the default, every shipped one) is trained on rows ``[x_t, x_dot_t, f_h_t]`` labelled with
``f_h_{t+s}`` (:func:`skill_model.features.pair_rows`): the newest state it sees is one network step older than the
wrench it predicts. :class:`~skill_model.policy.SkillPolicy` feeds it the state of the current tick instead, one
step fresher than in training. :class:`PreviousTickPolicy` feeds, at each tick, the state of that world's previous
tick together with the wrench applied since (held from that tick on): exactly a training row. Measured against the
plain closed loop in docs/skill_model.md ("Which wrench with which state"); it is also the rollout a robomimic policy
trained on an export's ``x_prev``, ``x_dot_prev``, ``f_h_prev`` keys needs (docs/datasets.md).
"""

from __future__ import annotations

from typing import Protocol

import torch


class TickingPolicy(Protocol):
    """A batched policy that re-predicts every ``hold`` frames counted from each world's reset (``SkillPolicy``)."""

    num_worlds: int
    hold: int
    device: torch.device

    def reset(self, mask: torch.Tensor | None = None) -> None: ...

    def act(self, x: torch.Tensor, x_dot: torch.Tensor, f_h_prev: torch.Tensor) -> torch.Tensor: ...


class PreviousTickPolicy:
    """Wraps ``policy`` so that each world's tick sees the ``x``, ``x_dot`` of its previous tick.

    Call :meth:`act` once per frame, as the wrapped policy. At a world's tick (every ``policy.hold`` frames from its
    reset) the wrapped policy gets the pose and twist that world had at its previous tick and the caller's
    ``f_h_prev`` (the wrench applied in the previous frame: the one held since that tick); the first tick after a
    reset gets the current state (nothing earlier; the world is at rest). Between ticks it gets the current state,
    which it does not predict from. ``status`` is the wrapped policy's.
    """

    def __init__(self, policy: TickingPolicy):
        self.policy = policy
        self.num_worlds, self.hold, self.device = policy.num_worlds, int(policy.hold), policy.device
        self._x = torch.zeros(self.num_worlds, 7, device=self.device)
        self._x_dot = torch.zeros(self.num_worlds, 6, device=self.device)
        self._fresh = torch.ones(self.num_worlds, dtype=torch.bool, device=self.device)
        self._age = torch.zeros(self.num_worlds, dtype=torch.long, device=self.device)

    @property
    def status(self) -> torch.Tensor:
        """``(B,)`` int8 per-world status of the wrapped policy's last call."""
        return self.policy.status

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Reset the worlds where ``mask (B,)`` is True (all if ``None``): the wrapped policy's and their stored state."""
        self.policy.reset(mask)
        every = torch.ones_like(self._fresh) if mask is None else mask.to(self.device)
        self._fresh = self._fresh | every
        self._age = torch.where(every, 0, self._age)

    def act(self, x: torch.Tensor, x_dot: torch.Tensor, f_h_prev: torch.Tensor) -> torch.Tensor:
        """Wrench ``(B, 6)`` [N, N m] to apply this frame, from ``x (B, 7)`` [m], ``x_dot (B, 6)`` [m/s, rad/s] and
        ``f_h_prev (B, 6)`` [N, N m] (the wrench applied in the previous frame), as :meth:`SkillPolicy.act`."""
        due = self._age % self.hold == 0
        late = (due & ~self._fresh)[:, None]
        seen_x = torch.where(late, self._x.to(x.dtype), x)
        seen_x_dot = torch.where(late, self._x_dot.to(x_dot.dtype), x_dot)
        self._x = torch.where(due[:, None], x.to(self._x.dtype), self._x)
        self._x_dot = torch.where(due[:, None], x_dot.to(self._x_dot.dtype), self._x_dot)
        self._fresh = self._fresh & ~due
        self._age += 1
        return self.policy.act(seen_x, seen_x_dot, f_h_prev)
