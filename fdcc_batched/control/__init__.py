"""FDCC controllers (thesis chapter 4, Algorithm 1) batched over robots, plus JI/DLS/SDLS admittance for comparison."""

from .config import (ControllerConfig, compliance_control, free_force_control, motion_tracking,
                     reference_compliance_control, reference_force_control, reference_motion_control)
from .controller import FDCC, ControllerState, StepOutput
from .pose import pose_error
from .validate import Status

__all__ = [
    "FDCC", "ControllerConfig", "ControllerState", "Status", "StepOutput", "compliance_control",
    "free_force_control", "motion_tracking", "pose_error", "reference_compliance_control", "reference_force_control",
    "reference_motion_control",
]
