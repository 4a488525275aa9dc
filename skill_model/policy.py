"""Stateful, batched inference of a trained skill (section 3.3.5) for closed-loop rollouts."""

from __future__ import annotations

import os

import torch

from skill_model.checkpoint import load_skill_model
from skill_model.mdn import MixtureParams, mixture_mean, sample_mixture
from skill_model.model import SkillModel

MODES = ("sample", "mean", "low_noise")
#: per-world :attr:`SkillPolicy.status` codes (int8)
POLICY_STATUS = {0: "ok", 1: "nonfinite_input", 2: "bad_quaternion", 3: "nonfinite_output"}
# |‖q‖ - 1| beyond this is not a unit quaternion (float32 simulator state keeps ~1e-7)
QUAT_TOL = 1.0e-3


class SkillPolicy:
    """Runs a :class:`SkillModel` step by step over ``num_worlds`` worlds with an infinite horizon.

    The encoder state (``(h, c)`` for the LSTM) is carried across the whole rollout and only cleared by
    :meth:`reset`. Call :meth:`act` once per simulator frame; each world re-predicts every ``hold`` frames
    (counted from its last reset) and holds its wrench in between (zero-order hold), so e.g. ``hold = 10``
    runs the skill at 10 Hz inside a 100 Hz simulation. Worlds not due keep their state untouched.

    Modes: ``"sample"`` draws from the mixture (categorical over α, then Gaussian), ``"mean"`` returns the
    least-squares estimate ``Σ α_i μ_i``, ``"low_noise"`` samples with σ scaled by ``noise_scale``.
    The predicted wrench is multiplied by ``strength`` (the "default strength" of section 3.2.3); the
    wrench fed back as ``f_h_prev`` is divided by it again before it enters the network, because the
    model was trained on unscaled wrenches: fed back as applied, ``strength > 1`` compounds every step
    (``f_{t+1} ≈ strength · f_t``) and the wrench runs away to the device limit.
    Random draws come from a ``torch.Generator`` seeded with ``seed`` on ``device``.
    A model trained with ``start_padding`` P (:class:`~skill_model.model.ModelConfig`) had P rest rows before
    every demonstration; a fresh world (after :meth:`reset`) is primed the same way at its first tick: the
    encoder first runs over P rows of its current pose with zero twist and wrench.

    Bad inputs are handled per world: a world whose ``x``, ``x_dot`` or ``f_h_prev`` holds NaN/inf or whose
    ``x`` quaternion is not unit (or whose prediction comes out non-finite) gets a non-zero
    :attr:`status` (``POLICY_STATUS``) for that call, a zero wrench, and keeps its encoder state and held wrench
    untouched (a tick missed this way waits for the world's next one); the network sees a harmless
    stand-in row for it, so every other world's output is bit-identical to a run without the bad world. Pass ``status`` on with
    :meth:`warp_assembly.sim.AssemblySim.flag` to freeze such worlds in the simulator.
    """

    def __init__(
        self,
        model: SkillModel,
        num_worlds: int,
        mode: str = "sample",
        hold: int = 1,
        strength: float = 1.0,
        noise_scale: float = 0.5,
        seed: int = 0,
        device: torch.device | str | None = None,
    ):
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}; got {mode!r}")
        if num_worlds < 1 or hold < 1:
            raise ValueError(f"num_worlds and hold must be >= 1; got {num_worlds}, {hold}")
        if not strength > 0:
            raise ValueError(f"strength must be > 0; got {strength}")
        self.device = torch.device(device) if device is not None else next(model.parameters()).device
        self.model = model.to(self.device).eval()
        self.num_worlds, self.mode, self.hold = num_worlds, mode, hold
        self.strength, self.noise_scale = float(strength), float(noise_scale)
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        m = model.config.units
        zeros = torch.zeros(1, num_worlds, m, device=self.device)
        cell = model.config.cell
        self._initial = (zeros, zeros) if cell == "lstm" else zeros if cell == "gru" else None
        self._state = self._initial
        self._f_h = torch.zeros(num_worlds, 6, device=self.device)
        self._age = torch.zeros(num_worlds, dtype=torch.long, device=self.device)
        # worlds that have not taken a prediction since their reset (primed first when start_padding > 0)
        self._fresh = torch.ones(num_worlds, dtype=torch.bool, device=self.device)
        self._maybe_fresh = True
        self.status = torch.zeros(num_worlds, dtype=torch.int8, device=self.device)
        # frame phases (mod hold) at which some world may be due; a superset, so no device sync is needed
        self._frame = 0
        self._phases = {0}

    @classmethod
    def from_checkpoint(
        cls, path: str | os.PathLike, num_worlds: int, device: torch.device | str = "cpu", **kwargs
    ) -> SkillPolicy:
        """A policy around the model stored at ``path`` (see :func:`skill_model.checkpoint.load_skill_model`)."""
        return cls(load_skill_model(path, device), num_worlds, device=device, **kwargs)

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Clear state and held wrench of the worlds where ``mask (B,)`` is True (all worlds if ``None``);
        they predict afresh at their next :meth:`act`."""
        phase = self._frame % self.hold
        if mask is None:
            self._state = self._initial
            self._f_h = torch.zeros_like(self._f_h)
            self._age = torch.zeros_like(self._age)
            self._fresh = torch.ones_like(self._fresh)
            self._maybe_fresh = True
            self.status = torch.zeros_like(self.status)
            self._phases = {phase}
            return
        if mask.shape != (self.num_worlds,) or mask.dtype != torch.bool:
            raise ValueError(f"mask must be a bool tensor of shape ({self.num_worlds},); got {mask.dtype} {tuple(mask.shape)}")
        mask = mask.to(self.device)
        keep = ~mask
        self._state = self._merge(keep, self._state, self._initial)
        self._f_h = torch.where(mask[:, None], 0.0, self._f_h)
        self._age = torch.where(mask, 0, self._age)
        self._fresh = self._fresh | mask
        self._maybe_fresh = True
        self.status = torch.where(mask, 0, self.status).to(torch.int8)
        self._phases.add(phase)

    @torch.no_grad()
    def act(self, x: torch.Tensor, x_dot: torch.Tensor, f_h_prev: torch.Tensor) -> torch.Tensor:
        """Wrench ``f_h (B, 6)`` [N, N m] to apply this frame.

        ``x (B, 7)`` pose ``[x, y, z, qw, qx, qy, qz]`` [m], ``x_dot (B, 6)`` twist ``[v, ω]`` [m/s, rad/s] and
        ``f_h_prev (B, 6)`` the wrench applied in the previous frame, all in the frames the model was
        trained in (section 3.4.1), on the policy's device.
        """
        rows = self._rows(x, x_dot, f_h_prev / self.strength)
        # per-world checks without a device sync: a row sum is non-finite iff an entry is (or overflows)
        nonfinite = ~torch.isfinite(rows.sum(dim=1))
        bad_quat = (rows[:, 3:7].norm(dim=1) - 1.0).abs() > QUAT_TOL
        status = torch.where(bad_quat, 2, 0).to(torch.int8)
        status = torch.where(nonfinite, torch.ones_like(status), status)
        good = status == 0
        # bad rows go through the network as the standardiser's mean (zeros after standardising), so no
        # NaN enters the batch; their results are discarded below
        rows = torch.where(good[:, None], rows, self.model.in_mean.to(rows.dtype)[None, :])
        if self._frame % self.hold in self._phases:
            due = self._age % self.hold == 0
            params, state = self._predict(rows, due & good)
            f_h = self.strength * self.model.wrench_from_standard(self._draw(params))
            out_bad = good & ~torch.isfinite(f_h.sum(dim=1)) & due
            status = torch.where(out_bad, torch.full_like(status, 3), status)
            take = due & (status == 0)
            self._commit(take, state)
            self._f_h = torch.where(take[:, None], f_h, self._f_h)
            self._fresh = self._fresh & ~take
        ok = status == 0
        self.status = status
        self._frame += 1
        # age runs on for flagged worlds too: their prediction phase (which `_phases` tracks) stays put
        self._age += 1
        return torch.where(ok[:, None], self._f_h, torch.zeros_like(self._f_h))

    def _predict(self, rows: torch.Tensor, due: torch.Tensor):
        """The mixture for this tick's ``rows (B, 19)`` and the encoder state after it, stepped from each world's
        own state (``due (B,)``: the worlds whose prediction counts; the others' results are discarded)."""
        return self.model(self.model.standardise_inputs(rows).unsqueeze(1), self._primed(rows, due))

    def _commit(self, take: torch.Tensor, state) -> None:
        """Keep the new state of the worlds ``take (B,)`` whose prediction was taken."""
        self._state = self._merge(take, state, self._state)

    def _primed(self, rows: torch.Tensor, due: torch.Tensor):
        """The encoder state to step from: the worlds' own, except that fresh ``due`` worlds of a model
        trained with ``start_padding`` P start from the state after P rest rows at their pose ``rows[:, :7]``."""
        pad = self.model.config.start_padding
        if pad == 0 or not self._maybe_fresh:
            return self._state
        prime = due & self._fresh
        # one device sync per tick, and only until every world has taken its first prediction
        if not bool(prime.any()):
            self._maybe_fresh = bool(self._fresh.any())
            return self._state
        seq = self.model.standardise_inputs(self._rest_rows(rows)).unsqueeze(1).expand(-1, pad, -1)
        _, primed = self.model.encode(seq, self._initial)
        return self._merge(prime, primed, self._state)

    @staticmethod
    def _rest_rows(rows: torch.Tensor) -> torch.Tensor:
        """Rows ``(B, 19)`` at rest at the worlds' poses ``rows[:, :7]``: zero twist and wrench, as a padded model's
        training saw before each demonstration."""
        rest = torch.zeros_like(rows)
        rest[:, :7] = rows[:, :7]
        return rest

    def _draw(self, params: MixtureParams) -> torch.Tensor:
        if self.mode == "mean":
            return mixture_mean(params)
        scale = 1.0 if self.mode == "sample" else self.noise_scale
        return sample_mixture(params, self.generator, scale)

    def _rows(self, x: torch.Tensor, x_dot: torch.Tensor, f_h_prev: torch.Tensor) -> torch.Tensor:
        parts = []
        for name, arr, width in (("x", x, 7), ("x_dot", x_dot, 6), ("f_h_prev", f_h_prev, 6)):
            if not isinstance(arr, torch.Tensor) or arr.shape != (self.num_worlds, width):
                shape = tuple(arr.shape) if hasattr(arr, "shape") else type(arr).__name__
                raise ValueError(f"{name} must be a tensor of shape ({self.num_worlds}, {width}); got {shape}")
            if arr.device != self.device:
                raise ValueError(f"{name} is on {arr.device}, the policy on {self.device}")
            parts.append(arr.to(torch.float32))
        return torch.cat(parts, dim=-1)

    @staticmethod
    def _merge(take_new: torch.Tensor, new, old):
        """Per-world choice between two encoder states (tensors ``(1, B, m)`` or tuples of them)."""
        if new is None:
            return None
        if isinstance(new, tuple):
            return tuple(SkillPolicy._merge(take_new, n, o) for n, o in zip(new, old))
        return torch.where(take_new[None, :, None], new, old)
