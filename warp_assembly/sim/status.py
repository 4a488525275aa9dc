"""Per-world simulator status: one code per world in a ``(B,)`` int32 array, 0 while the world runs.

A non-zero code freezes its world until ``AssemblySim.reset``; the first reason is kept. Kernels read the
codes as compile-time constants (``wp.static(Status.X.value)``); reports and JSON show :attr:`Status.label`.
"""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    """Why a world stopped (``label``: the lower-case name users see, e.g. ``"nonfinite_input"``).

    Set by the frame kernel: NONFINITE_INPUT (also by the target import), NONFINITE_STATE, PENETRATION,
    SPEED, COUPLING, DEPTH_JUMP; by the caller: PARKED (``AssemblySim.flag``, a finished trial: frozen on
    purpose, not an instability); at the boundary before the launch: WRENCH_OUT_OF_RANGE.
    """

    OK = 0
    NONFINITE_INPUT = 1  # NaN/inf in f_h, or a non-finite or non-unit coupling target
    NONFINITE_STATE = 2  # the step produced NaN/inf
    PENETRATION = 3  # deeper than SimParams.max_penetration
    SPEED = 4  # |v| above SimParams.max_speed
    COUPLING = 5  # part farther from its coupling target than CouplingConfig.max_stretch / max_angle
    PARKED = 6
    DEPTH_JUMP = 7  # a sample found deeper than the part's motion allows: a contact missed before
    WRENCH_OUT_OF_RANGE = 8  # finite f_h beyond AssemblySim.wrench_limit

    @property
    def label(self) -> str:
        """The name in reports and JSON (``"ok"``, ``"parked"``, ``"wrench_out_of_range"``, ...)."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> Status:
        """The status called ``label``; ``ValueError`` naming the valid labels otherwise."""
        for s in cls:
            if s.label == label:
                return s
        raise ValueError(f"unknown status {label!r}; expected one of {[s.label for s in cls]}")


def status_name(code: int) -> str:
    """``Status(code).label`` for an int code (e.g. an entry of ``SimState.status``)."""
    return Status(int(code)).label
