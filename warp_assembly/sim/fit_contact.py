"""Fitting a contact parameter (``mu``, ``k_p`` or ``d_lin``) to a recorded trajectory by gradient descent.

The reference is recorded with the fused ``AssemblySim``; the fit differentiates ``DiffSim`` rollouts
with ``wp.Tape`` and takes Adam steps on ``log(value)`` (scale-free, and the value stays positive).
``sliding_case`` builds the example: pegs pressed onto the top face of the peg-in-hole plate and pushed
along it, so the trajectory depends smoothly on ``mu`` (Coulomb sliding, no stick/slip switching).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import torch
import warp as wp
from tqdm import tqdm

from warp_assembly.sim.differentiable import FIT_PARAMETERS, ContactParams, DiffSim, trajectory_loss
from warp_assembly.sim.params import SimParams
from warp_assembly.sim.simulator import AssemblySim
from warp_assembly.tasks.base import AssemblyTask


@dataclass
class FitResult:
    """Outcome of ``fit_contact_parameter``.

    name: the fitted parameter; initial / fitted: its start and best value (SI); losses: (iterations,)
    trajectory loss [m^2] at each iterate; values: (iterations,) the iterates; grads: (iterations,)
    d(loss)/d(value) from the tape.
    """

    name: str
    initial: float
    fitted: float
    losses: list = field(default_factory=list)
    values: list = field(default_factory=list)
    grads: list = field(default_factory=list)


def sliding_case(task: AssemblyTask, num_worlds: int, frames: int, generator: torch.Generator, press: float = 5.0,
                 push: float = 10.0, radius: float = 0.011) -> tuple[torch.Tensor, torch.Tensor]:
    """Start poses (B, 7) and constant wrenches (T, B, 6) that slide pegs over the plate's top face.

    Each world's peg stands upright 20 um above the plate at ``radius`` [m] from the hole's axis (random
    angle), pressed down by ``press`` [N] and pushed tangentially by ``push`` [N] (random sense); with
    ``push > mu * press`` it slides at about ``(push - mu press) / d_lin``. Only for ``peg_in_hole``.
    """
    if task.name != "peg_in_hole":
        raise ValueError(f"sliding_case needs the peg_in_hole task (a flat plate top), got {task.name!r}")
    if num_worlds < 1 or frames < 1:
        raise ValueError(f"num_worlds and frames must be >= 1, got {num_worlds}, {frames}")
    peg_r = 0.5 * float(task.info["peg_width"])
    hole_r = peg_r + 0.5 * float(task.info["clearance"])
    plate_half = float(np.min(np.abs(task.passive.mesh.bounds[:, :2])))
    travel = push / task.sim_params.d_lin * frames * task.sim_params.frame_dt
    if radius - peg_r <= hole_r or math.hypot(radius, travel) + peg_r >= plate_half:
        raise ValueError(f"radius {radius} m: the peg (r = {peg_r} m, travel up to {travel:.4f} m) must stay between "
                         f"the hole (r = {hole_r} m) and the plate's edge ({plate_half} m)")
    phi = torch.rand(num_worlds, generator=generator, dtype=torch.float64) * 2 * math.pi
    sense = torch.where(torch.rand(num_worlds, generator=generator) < 0.5, -1.0, 1.0).to(torch.float64)
    starts = torch.zeros(num_worlds, 7, dtype=torch.float64)
    starts[:, 0] = radius * torch.cos(phi)
    starts[:, 1] = radius * torch.sin(phi)
    starts[:, 2] = float(task.info["entry_z"]) + 2.0e-5
    starts[:, 3] = 1.0
    f = torch.zeros(frames, num_worlds, 6, dtype=torch.float64)
    f[:, :, 0] = -push * sense * torch.sin(phi)
    f[:, :, 1] = push * sense * torch.cos(phi)
    f[:, :, 2] = -press
    return starts.float(), f.float()


def record_reference(task: AssemblyTask, params: SimParams, start_poses: torch.Tensor, f_h: torch.Tensor,
                     device: str = "cpu") -> torch.Tensor:
    """(T+1, B, 7) poses from the fused ``AssemblySim`` (the "ground truth") under ``f_h`` (T, B, 6)."""
    sim = AssemblySim(task, start_poses.shape[0], params, device=device)
    xs = [sim.reset(start_poses).x]
    for t in range(f_h.shape[0]):
        xs.append(sim.step(f_h[t]).x)
    if sim.unstable():
        raise RuntimeError(f"the reference rollout went unstable: {sim.unstable()}")
    return torch.stack(xs)


def fit_contact_parameter(sim: DiffSim, start_poses: torch.Tensor, f_h: torch.Tensor, x_ref: torch.Tensor,
                          name: str = "mu", initial: float = 0.8, iterations: int = 30, lr: float = 0.1,
                          lr_decay: float = 0.9, rot_weight: float = 0.0, progress: bool = False) -> FitResult:
    """Fit ``name`` (one of ``FIT_PARAMETERS``) so that ``sim``'s rollouts match ``x_ref``.

    start_poses (B, 7), f_h (T, B, 6), x_ref (T+1, B, 7); the other parameters are ``sim.params``.
    Adam on ``log(value)`` with step ``lr * lr_decay**k``; ``fitted`` is the iterate of lowest loss.
    """
    if name not in FIT_PARAMETERS:
        raise ValueError(f"can fit one of {FIT_PARAMETERS}, got {name!r}")
    if not (math.isfinite(initial) and initial > 0.0):
        raise ValueError(f"initial {name} must be finite and > 0, got {initial}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    theta = torch.tensor([math.log(initial)], dtype=torch.float64, requires_grad=True)
    # little momentum: on this smooth 1-D loss Adam's default beta1 = 0.9 overshoots the minimum by ~10 %
    opt = torch.optim.Adam([theta], lr=lr, betas=(0.6, 0.9))
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=lr_decay)
    ref = wp.array(x_ref.float().cpu().numpy(), dtype=wp.float32, device=sim.device)
    result = FitResult(name=name, initial=float(initial), fitted=float(initial))
    for _ in tqdm(range(iterations), desc=f"fit {name}", disable=not progress):
        value = math.exp(theta.item())
        contact = ContactParams.from_sim_params(replace(sim.params, **{name: value}), sim.device, requires_grad=True)
        traj, tape = sim.rollout(start_poses, f_h, contact)
        loss = trajectory_loss(traj.x, ref, tape=tape, rot_weight=rot_weight)
        tape.backward(loss)
        grad = contact.grads()[name]
        result.losses.append(float(loss.numpy()[0]))
        result.values.append(value)
        result.grads.append(grad)
        opt.zero_grad()
        theta.grad = torch.tensor([grad * value], dtype=torch.float64)  # chain rule through value = exp(theta)
        opt.step()
        sched.step()
    result.fitted = result.values[int(np.argmin(result.losses))]
    return result
