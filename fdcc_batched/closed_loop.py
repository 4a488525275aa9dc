"""Closed loop of an FDCC controller and a simulated arm, batched, with per-cycle logs."""

from __future__ import annotations

from collections.abc import Callable

import torch
from tqdm import tqdm

from .control.controller import FDCC
from .plant.arm import SimulatedArm

LOG_FIELDS = ("q", "q_cmd", "q_dot_cmd", "x", "f", "f_contact", "gap", "status", "f_n")


def run_closed_loop(controller: FDCC, arm: SimulatedArm, steps: int,
                    targets: Callable[[int, float], tuple[torch.Tensor, torch.Tensor, torch.Tensor]],
                    person: Callable[[float], torch.Tensor | None] | None = None,
                    log: tuple[str, ...] = LOG_FIELDS, progress: bool = False) -> dict[str, torch.Tensor]:
    """Run ``steps`` control cycles: measure, control, command (the arm adds its own latency).

    Args:
        controller: the batched controller (its robot matches ``arm``'s).
        arm: the plant, in its start state; the controller starts at rest at the arm's joints.
        steps: number of control cycles.
        targets: ``(k, t) -> (x_d (B, 7), x_dot_d (B, 6), f_d (B, 6))`` at cycle ``k``, time ``t`` (s).
        person: ``t -> (B, 3)`` or ``(3,)`` force (N, base frame) at the handle, or ``None``.
        log: fields to record each cycle (see :data:`LOG_FIELDS`; ``x`` is the actual pose of the
            controlled frame, ``f`` the sensor reading, ``q_dot_cmd`` in rad per virtual second).

    Returns:
        ``{field: (steps, B, ...)}`` tensors, plus ``t`` ``(steps,)`` in s.
    """
    unknown = set(log) - set(LOG_FIELDS)
    if unknown:
        raise ValueError(f"unknown log fields {sorted(unknown)}; expected a subset of {LOG_FIELDS}")
    state = controller.initial_state(arm.servo.q)
    rec: dict[str, list] = {k: [] for k in log}
    times = []
    for k in tqdm(range(steps), disable=not progress, desc="closed loop", leave=False):
        t = arm.time
        F = None if person is None else person(t)
        m = arm.measure(F)
        x_d, x_dot_d, f_d = targets(k, t)
        out = controller.step(state, x_d, x_dot_d, f_d, m.q, m.q_dot, m.f)
        state = out.state
        arm.step(out.q)
        values = {"q": m.q, "q_cmd": out.q, "q_dot_cmd": out.q_dot, "x": out.x, "f": m.f,
                  "f_contact": m.f_contact, "gap": m.gap, "status": out.status, "f_n": out.f_n}
        for key in log:
            rec[key].append(values[key])
        times.append(t)
    result = {k: torch.stack(v) for k, v in rec.items()}
    result["t"] = torch.tensor(times, dtype=arm.robot.dtype)
    return result
