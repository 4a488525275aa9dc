"""Per-robot input checks: a bad row gets a status code and the controller holds that robot's last command."""

from __future__ import annotations

from enum import IntEnum

import torch


class Status(IntEnum):
    """Per-robot controller status (a ``(B,)`` int8 tensor holds these values)."""

    OK = 0
    NONFINITE_INPUT = 1  # NaN or inf in any input of the robot
    BAD_QUATERNION = 2  # target orientation not a unit quaternion (|norm - 1| > 1e-3)
    Q_OUT_OF_RANGE = 3  # measured q beyond the joint limits by more than q_tolerance
    WRENCH_OUT_OF_RANGE = 4  # sensor or target force/torque beyond max_force / max_torque
    NUMERICAL_FAILURE = 5  # fused kernel only: H or J J^T not positive definite, or a non-finite result


def check_shapes(batch: int, dof: int, dtype: torch.dtype, device: torch.device, **tensors: torch.Tensor) -> None:
    """Raise for inputs that cannot be checked per robot at all (wrong type, shape, dtype or device).

    The fused cycle hands raw pointers to a kernel launched over ``batch`` rows, so a wrong shape here would
    read out of bounds; ``state_q`` / ``state_q_dot`` / ``state_f_n`` name the :class:`ControllerState` fields.
    """
    widths = {"x_d": 7, "x_dot_d": 6, "f_d": 6, "f": 6, "q": dof, "q_dot": dof,
              "state_q": dof, "state_q_dot": dof, "state_f_n": 6}
    for key, t in tensors.items():
        want = (batch, widths[key])
        name = key.replace("state_", "state.")
        if not isinstance(t, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor of shape {want}, got {type(t).__name__}")
        if tuple(t.shape) != want:
            raise ValueError(f"{name} must have shape {want}, got {tuple(t.shape)}")
        if t.dtype != dtype or t.device != device:
            raise TypeError(f"{name} must be {dtype} on {device}, got {t.dtype} on {t.device}")


def input_status(x_d, x_dot_d, f_d, q, q_dot, f, lower, upper, q_tolerance: float, max_force: float,
                 max_torque: float) -> torch.Tensor:
    """Status ``(B,)`` int8 of each robot's inputs (shapes as in :meth:`FDCC.step`); the first failing check wins."""
    rows = torch.cat([x_d, x_dot_d, f_d, q, q_dot, f], dim=-1)
    # a row sum is NaN/inf iff an entry is (or on overflow, which the range checks reject anyway); this
    # checks B numbers instead of B x 38, and torch.isfinite is slow per element on CPU
    nonfinite = ~torch.isfinite(rows.sum(-1))
    quat_bad = ((x_d[:, 3:].norm(dim=-1) - 1.0).abs() > 1e-3)
    q_bad = ((q < lower - q_tolerance) | (q > upper + q_tolerance)).any(-1)
    wr_bad = torch.zeros_like(nonfinite)
    for w in (f, f_d):
        wr_bad |= (w[:, :3].norm(dim=-1) > max_force) | (w[:, 3:].norm(dim=-1) > max_torque)
    status = torch.zeros(q.shape[0], dtype=torch.int8, device=q.device)
    for code, mask in ((Status.WRENCH_OUT_OF_RANGE, wr_bad), (Status.Q_OUT_OF_RANGE, q_bad),
                       (Status.BAD_QUATERNION, quat_bad), (Status.NONFINITE_INPUT, nonfinite)):
        status = torch.where(mask, torch.full_like(status, int(code)), status)
    return status
