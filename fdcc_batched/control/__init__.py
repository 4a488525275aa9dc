"""FDCC controllers (thesis chapter 4, Algorithm 1) batched over robots, plus JI/DLS/SDLS admittance for comparison."""

from .config import ControllerConfig, compliance_control, free_force_control, motion_tracking
from .controller import FDCC, ControllerState, StepOutput
from .pose import matrix_from_pose, pose_error, pose_from_matrix, quaternion_log
from .validate import Status

__all__ = [
    "FDCC", "ControllerConfig", "ControllerState", "Status", "StepOutput", "compliance_control",
    "free_force_control", "matrix_from_pose", "motion_tracking", "pose_error", "pose_from_matrix", "quaternion_log",
]
