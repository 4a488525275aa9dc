"""Physical and numerical parameters of the assembly simulator (thesis section 3.2.2-3.2.3)."""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field


@dataclass
class SimParams:
    """Parameters of one batch of assembly worlds (SI units).

    Dynamics (eq. 3.7): real mass and inertia of the active part, strong velocity damping, so that a
    constant ``f_h`` gives the steady twist ``f_h / d``.
    Contact (eq. 3.3-3.6): per sample point a spring ``k_p`` [N/m] on the penetration depth and a damper
    ``k_d`` [N s/m] ramped in over the first ``ramp_depth`` [m] of depth (so touching contacts do not
    snap); Coulomb friction ``mu``: a sticking point holds by a tangential spring ``k_t`` [N/m] anchored
    where it stuck, which breaks at ``mu * lambda``; a slipping point by the damper ``mu lambda / |w_t|``
    (lagged from the previous substep, regularised below ``slip_velocity`` [m/s] and capped at ``c_stick``
    [N s/m]); a point slower than ``stick_velocity`` [m/s] sticks (``contact.py``).
    Instability (per world): non-finite state, penetration beyond ``max_penetration`` [m] or a speed
    beyond ``max_speed`` [m/s] flags the world (see ``Status``) and freezes it until reset.
    """

    mass: float = 0.1
    inertia: tuple = (2.0e-5, 2.0e-5, 2.0e-5)
    d_lin: float = 2000.0
    d_rot: float = 5.0
    k_p: float = 2.0e5
    k_d: float = 50.0
    ramp_depth: float = 1.0e-5
    mu: float = 0.8
    k_t: float = 2.0e5
    c_stick: float = 1.0e6
    slip_velocity: float = 1.0e-6
    stick_velocity: float = 1.0e-4
    frame_dt: float = 0.01
    substeps: int = 2
    normal_eps: float = 1.0e-5
    max_penetration: float = 2.0e-3
    max_speed: float = 1.0
    success_tolerance: float = 5.0e-4
    success_angle: float = math.radians(2.0)
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        positive = ["mass", "d_lin", "d_rot", "k_p", "ramp_depth", "k_t", "c_stick", "slip_velocity",
                    "stick_velocity", "frame_dt",
                    "normal_eps", "max_penetration", "max_speed", "success_tolerance", "success_angle"]
        for name in positive:
            v = float(getattr(self, name))
            if not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"SimParams.{name} must be a finite value > 0, got {getattr(self, name)!r}")
        for name in ["k_d", "mu"]:
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0:
                raise ValueError(f"SimParams.{name} must be finite and >= 0, got {v!r}")
        # `min(inertia) <= 0` alone lets NaN through (every comparison with NaN is False)
        try:
            moments = [float(v) for v in self.inertia]
        except (TypeError, ValueError) as err:
            raise ValueError(f"SimParams.inertia must be 3 positive principal moments in kg m^2, got {self.inertia!r}") from err
        if len(moments) != 3 or not all(math.isfinite(v) and v > 0.0 for v in moments):
            raise ValueError(f"SimParams.inertia must be 3 finite positive principal moments in kg m^2, got {self.inertia}")
        sub = self.substeps
        if isinstance(sub, bool) or not isinstance(sub, numbers.Real) or not math.isfinite(sub) or sub != int(sub) or sub < 1:
            raise ValueError(f"SimParams.substeps must be an integer >= 1, got {self.substeps!r}")
        if not math.isfinite(float(self.success_angle)) or self.success_angle > math.pi:
            raise ValueError(f"SimParams.success_angle must be in (0, pi] rad, got {self.success_angle}")
        self.inertia = tuple(float(v) for v in self.inertia)
        self.substeps = int(self.substeps)

    @property
    def dt(self) -> float:
        """Physics substep (s)."""
        return self.frame_dt / self.substeps

    def to_dict(self) -> dict:
        return asdict(self)
