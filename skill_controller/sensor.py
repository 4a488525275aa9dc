"""A batched wrist force-torque sensor: bias, white noise and a first-order low-pass filter."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class SensorConfig:
    """Wrist F/T sensor model (defaults: the order of a UR10e's built-in sensor after its own filtering).

    Attributes:
        force_noise / torque_noise: standard deviation of white noise per sample (N, N m).
        force_bias / torque_bias: constant offset added to every reading, 3 values each (N, N m).
        cutoff_hz: first-order low-pass corner (Hz); ``inf`` for none.
        seed: seed of the noise generator.
    """

    force_noise: float = 0.2
    torque_noise: float = 0.005
    force_bias: tuple = (0.0, 0.0, 0.0)
    torque_bias: tuple = (0.0, 0.0, 0.0)
    cutoff_hz: float = 200.0
    seed: int = 0

    def __post_init__(self):
        for name in ("force_noise", "torque_noise"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"SensorConfig.{name} must be finite and >= 0, got {v!r}")
        for name in ("force_bias", "torque_bias"):
            v = tuple(getattr(self, name))
            if len(v) != 3 or not all(math.isfinite(float(c)) for c in v):
                raise ValueError(f"SensorConfig.{name} must be 3 finite values, got {getattr(self, name)!r}")
            object.__setattr__(self, name, tuple(float(c) for c in v))
        if not (isinstance(self.cutoff_hz, (int, float)) and self.cutoff_hz > 0 and not math.isnan(self.cutoff_hz)):
            raise ValueError(f"SensorConfig.cutoff_hz must be > 0 (inf for no filter), got {self.cutoff_hz!r}")


class WristSensor:
    """``B`` sensors sampled every ``period`` s: :meth:`read` turns true wrenches into readings.

    Args:
        config: the sensor model.
        num_worlds: B.
        period: sample period (s), the robot's control period.
        dtype / device: of the readings.
    """

    def __init__(self, config: SensorConfig, num_worlds: int, period: float, dtype=torch.float64,
                 device: str | torch.device = "cpu"):
        self.config = config
        kw = dict(dtype=dtype, device=device)
        self._sigma = torch.tensor([config.force_noise] * 3 + [config.torque_noise] * 3, **kw)
        self._bias = torch.tensor(config.force_bias + config.torque_bias, **kw)
        self._alpha = 1.0 if math.isinf(config.cutoff_hz) else 1.0 - math.exp(-2.0 * math.pi * config.cutoff_hz * period)
        self._gen = torch.Generator(device=device).manual_seed(int(config.seed))
        self._state = torch.zeros(num_worlds, 6, **kw)
        self._noisy = bool((self._sigma > 0).any())

    def reset(self, mask: torch.Tensor, wrench: torch.Tensor) -> None:
        """Settle the filters of the worlds in ``mask`` ``(B,)`` on ``wrench`` ``(B, 6)`` (no transient)."""
        self._state = torch.where(mask[:, None], wrench + self._bias, self._state)

    def read(self, wrench: torch.Tensor) -> torch.Tensor:
        """Reading ``(B, 6)`` of the true wrench ``(B, 6)`` (N, N m) this sample."""
        raw = wrench + self._bias
        if self._noisy:
            raw = raw + torch.randn(raw.shape, generator=self._gen, dtype=raw.dtype, device=raw.device) * self._sigma
        self._state = self._state + self._alpha * (raw - self._state)
        return self._state.clone()
