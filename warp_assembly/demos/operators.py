"""A family of simulated human operators: per-person traits drawn from a seeded distribution.

Section 3.2.4 found demonstrations that are "similar, except for scale and offset" for one person and a
multi-modal spread across trials; Fig. 5.2 shows durations falling with experience. An
:class:`OperatorFamily` describes the population (ranges of each trait); :func:`sample_operators` draws
``N`` people from it. Traits are plain ``(N,)`` tensors so that a batch of worlds gathers its operators'
traits with one index.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import torch

STRATEGIES = ("wiggle", "tilt", "backoff", "pause", "press")


@dataclass
class OperatorFamily:
    """Ranges ``(low, high)`` of the traits of a population of operators (uniform draws).

    Force and torque levels are fractions of the teach-device bounds (``force_limit``, ``torque_limit``);
    times are seconds, frequencies Hz. ``strategy_concentration`` is the Dirichlet concentration of each
    person's preference over ``STRATEGIES`` (small: strongly preferred strategies, a multi-modal
    population); ``backoff_weight`` scales how readily people back off and re-approach.
    ``learning_trials`` is the number of trials over which experience builds up (Fig. 5.2);
    ``learning_gain`` the fraction by which hesitation and stall patience improve with full experience.
    """

    force_level: tuple = (0.22, 0.5)
    torque_level: tuple = (0.35, 0.8)
    response_time: tuple = (0.2, 0.45)
    rot_response_time: tuple = (0.25, 0.6)
    latency_s: tuple = (0.04, 0.13)
    anticipation: tuple = (0.2, 0.9)
    noise: tuple = (0.02, 0.08)
    noise_time: tuple = (0.1, 0.4)
    wiggle_freq: tuple = (0.7, 2.5)
    wiggle_amp: tuple = (0.4, 1.0)
    wiggle_time: tuple = (1.0, 3.0)
    tilt_time: tuple = (0.8, 2.0)
    press_time: tuple = (0.8, 2.0)
    press_force: tuple = (0.2, 0.5)
    pause_time: tuple = (0.3, 1.5)
    hesitation: tuple = (0.2, 0.7)
    stall_window: tuple = (0.6, 1.6)
    cross_coupling: tuple = (-0.12, 0.12)
    strategy_concentration: float = 0.7
    backoff_weight: float = 0.3
    learning_trials: tuple = (5.0, 40.0)
    learning_gain: float = 0.6

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (tuple, list)):
                if len(v) != 2 or not float(v[0]) <= float(v[1]):
                    raise ValueError(f"OperatorFamily.{f.name} must be a range (low, high) with low <= high, got {v}")
                setattr(self, f.name, (float(v[0]), float(v[1])))
        if self.strategy_concentration <= 0 or self.backoff_weight < 0 or not 0 <= self.learning_gain < 1:
            raise ValueError("OperatorFamily: strategy_concentration > 0, backoff_weight >= 0, 0 <= learning_gain < 1 expected, "
                             f"got {self.strategy_concentration}, {self.backoff_weight}, {self.learning_gain}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Operators:
    """Traits of ``N`` operators, each an ``(N,)`` tensor (``strategy_weights`` ``(N, 5)``,
    ``wiggle_axis``/``tilt_axis``/``press_dir`` indices into the plan's axes, ``*_sign`` in ``{-1, 1}``)."""

    force_level: torch.Tensor
    torque_level: torch.Tensor
    response_time: torch.Tensor
    rot_response_time: torch.Tensor
    latency_s: torch.Tensor
    anticipation: torch.Tensor
    noise: torch.Tensor
    noise_time: torch.Tensor
    wiggle_freq: torch.Tensor
    wiggle_amp: torch.Tensor
    wiggle_time: torch.Tensor
    tilt_time: torch.Tensor
    press_time: torch.Tensor
    press_force: torch.Tensor
    pause_time: torch.Tensor
    hesitation: torch.Tensor
    stall_window: torch.Tensor
    cross_coupling: torch.Tensor
    learning_trials: torch.Tensor
    strategy_weights: torch.Tensor
    wiggle_axis: torch.Tensor
    wiggle_sign: torch.Tensor
    tilt_axis: torch.Tensor
    tilt_sign: torch.Tensor
    press_dir: torch.Tensor

    def __len__(self) -> int:
        return int(self.force_level.shape[0])

    def take(self, idx: torch.Tensor) -> Operators:
        """The operators at ``idx`` ``(n,)`` (one row per world)."""
        return Operators(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})

    def row(self, i: int) -> dict:
        """JSON-ready traits of operator ``i`` (for a demonstration's metadata)."""
        return {f.name: getattr(self, f.name)[i].tolist() for f in fields(self)}


def sample_operators(family: OperatorFamily, n: int, num_axes: tuple[int, int, int], generator: torch.Generator,
                     device: str | torch.device = "cpu") -> Operators:
    """Draw ``n`` operators from ``family``.

    Args:
        num_axes: how many wiggle axes, tilt axes and press directions the task's plan offers; each
            operator prefers one of each (different people wiggle about different axes).
        generator: a torch generator on ``device`` (derived from the run's seed).
    """
    if n < 1:
        raise ValueError(f"need at least one operator, got n={n}")

    def uni(rng: tuple) -> torch.Tensor:
        return rng[0] + (rng[1] - rng[0]) * torch.rand(n, generator=generator, device=device)

    def sign() -> torch.Tensor:
        return torch.where(torch.rand(n, generator=generator, device=device) < 0.5, -1.0, 1.0)

    def pick(k: int) -> torch.Tensor:
        return torch.randint(0, k, (n,), generator=generator, device=device)

    traits = {f.name: uni(getattr(family, f.name)) for f in fields(family) if isinstance(getattr(family, f.name), tuple)}
    # Dirichlet draws through normalised Gamma variates (torch's Dirichlet takes no generator)
    gamma = _gamma(torch.full((n, len(STRATEGIES)), family.strategy_concentration, device=device), generator)
    gamma[:, STRATEGIES.index("backoff")] *= family.backoff_weight
    weights = gamma / gamma.sum(1, keepdim=True).clamp_min(1e-12)
    n_wiggle, n_tilt, n_press = num_axes
    return Operators(strategy_weights=weights, wiggle_axis=pick(n_wiggle), wiggle_sign=sign(), tilt_axis=pick(n_tilt),
                     tilt_sign=sign(), press_dir=pick(n_press), **traits)


def _gamma(alpha: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Gamma(alpha, 1) samples with ``generator`` (Marsaglia-Tsang, boosted for alpha < 1)."""
    a = alpha + 1.0
    d = a - 1.0 / 3.0
    c = 1.0 / torch.sqrt(9.0 * d)
    out = torch.zeros_like(alpha)
    todo = torch.ones_like(alpha, dtype=torch.bool)
    while bool(todo.any()):  # rejection sampling; acceptance > 95 %, so two or three passes
        z = torch.randn(alpha.shape, generator=generator, device=alpha.device)
        u = torch.rand(alpha.shape, generator=generator, device=alpha.device)
        v = (1 + c * z) ** 3
        ok = (v > 0) & (torch.log(u.clamp_min(1e-30)) < 0.5 * z**2 + d - d * v + d * torch.log(v.clamp_min(1e-30)))
        out = torch.where(todo & ok, d * v, out)
        todo = todo & ~ok
    u = torch.rand(alpha.shape, generator=generator, device=alpha.device)
    return out * u ** (1.0 / alpha)
