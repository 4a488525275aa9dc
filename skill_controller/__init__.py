"""Skill controllers (thesis sections 3.4, 4.3.4, 5.3): a learned assembly skill drives batched FDCC arms
that hold the active part, in the arm-held assembly plant."""

from .plant import ArmHeldPlant, CellConfig, Measurement
from .sensor import SensorConfig, WristSensor

__all__ = ["ArmHeldPlant", "CellConfig", "Measurement", "SensorConfig", "WristSensor"]
