"""Simulated motion-actuated robots for FDCC: joint servos with latency, wrist sensor, surface contact, a person."""

from .arm import CONTROL_RATES_HZ, Measurement, PlantConfig, SimulatedArm
from .contact import SurfaceConfig, ToolContact
from .person import HandleProfile, trapezoid
from .servo import ServoConfig, ServoState, servo_init, servo_step

__all__ = [
    "CONTROL_RATES_HZ", "HandleProfile", "Measurement", "PlantConfig", "ServoConfig", "ServoState",
    "SimulatedArm", "SurfaceConfig", "ToolContact", "servo_init", "servo_step", "trapezoid",
]
