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
        # the model's constants, public for the fused arm loop (skill_controller.arm_loop), which applies them
        # in a kernel op for op as read() does
        self.sigma = torch.tensor([config.force_noise] * 3 + [config.torque_noise] * 3, **kw)
        self.bias = torch.tensor(config.force_bias + config.torque_bias, **kw)
        self.alpha = 1.0 if math.isinf(config.cutoff_hz) else 1.0 - math.exp(-2.0 * math.pi * config.cutoff_hz * period)
        self.noisy = bool((self.sigma > 0).any())
        self._gen = torch.Generator(device=device).manual_seed(int(config.seed))
        self.state = torch.zeros(num_worlds, 6, **kw)  # the filter's output, the last reading

    def reset(self, mask: torch.Tensor, wrench: torch.Tensor) -> None:
        """Settle the filters of the worlds in ``mask`` ``(B,)`` on ``wrench`` ``(B, 6)`` (no transient)."""
        self.state = torch.where(mask[:, None], wrench + self.bias, self.state)

    def read(self, wrench: torch.Tensor) -> torch.Tensor:
        """Reading ``(B, 6)`` of the true wrench ``(B, 6)`` (N, N m) this sample."""
        raw = wrench + self.bias
        if self.noisy:
            raw = raw + self._standard_noise(raw) * self.sigma
        self.state = self.state + self.alpha * (raw - self.state)
        return self.state.clone()

    def draw_noise(self, out: torch.Tensor) -> None:
        """Fill ``out`` ``(k, B, 6)`` with the standard normal draws of the next ``k`` readings, those :meth:`read`
        would make, advancing the generator likewise (the fused arm loop reads ``k`` samples in one launch)."""
        for sample in out:
            self._standard_noise(sample, out=sample)

    def _standard_noise(self, like: torch.Tensor, out: torch.Tensor | None = None) -> torch.Tensor:
        # one draw per sample, shaped (B, 6): torch's CPU generator makes normals in blocks of 16 and redraws a
        # partial last block, so a single draw of k samples equals k draws only when 6 B is a multiple of 16
        return torch.randn(like.shape, generator=self._gen, dtype=like.dtype, device=like.device, out=out)
