"""The skill's teachers as a closed-loop policy: the imitation-fidelity baseline (docs/imitation_fidelity.md).

A skill is judged against the people it imitates on the *same* starts, through the *same*
:func:`skill_model.evaluation.evaluate` (same simulator, wrench clip and success test): the durations of
the recorded demonstrations flatter the teachers, because a recording keeps only its successes.
:class:`TeacherPolicy` wraps the human-like demonstrators of ``warp_assembly.demos`` in the
:class:`~skill_model.evaluation.Policy` protocol: the people a recording session with ``seed`` draws
(operator family, count), each trial given to operator ``trial mod N`` as in the session, and each person's
experience drawn uniformly over what they had during a session of ``session_trials`` trials (Fig. 5.2:
people speed up with practice) — or, with ``recorded``, each trial's person and experience drawn from those of a
dataset's demonstrations (:func:`recorded_people`), the teachers as they were when they recorded it.
"""

from __future__ import annotations

import math
import os

import torch

from warp_assembly.demos.demonstrator import DemonstratorConfig, HumanLikeDemonstrator
from warp_assembly.demos.operators import OperatorFamily, sample_operators
from warp_assembly.demos.plans import plan_for_task
from warp_assembly.demos.teach_device import TeachDeviceModel
from warp_assembly.tasks.base import AssemblyTask


class TeacherPolicy:
    """``num_worlds`` human-like demonstrators steering the worlds of an evaluation.

    Args:
        task: the assembly task (its plan and teach-device bounds).
        num_worlds: B, the evaluation's batch.
        family: the operator population (``configs/operator/``).
        num_operators: people in the session (``record_demos.yaml``'s ``num_operators``).
        session_trials: trials of the recording session to match; a trial's experience is drawn from
            ``[0, session_trials / num_operators)``.
        seed: the recording's seed: the same people as ``record_demos.py seed=<seed>``.
        demonstrator: run-wide settings (latency buffer, per-trial scales); ``frame_dt`` must be the
            simulator's.
        device: torch device of the demonstrators.
        recorded: ``(operators, experience)``, (M,) person ids and (M,) trials done before, of recorded
            demonstrations (:func:`recorded_people`): each trial draws one pair uniformly instead of
            ``trial mod N`` and a uniform experience.
    """

    def __init__(self, task: AssemblyTask, num_worlds: int, family: OperatorFamily, num_operators: int = 12,
                 session_trials: int = 1026, seed: int = 0, demonstrator: DemonstratorConfig | None = None,
                 device: str = "cpu", recorded: tuple[torch.Tensor, torch.Tensor] | None = None):
        if num_worlds < 1 or num_operators < 1 or session_trials < 1:
            raise ValueError(f"num_worlds, num_operators and session_trials must be >= 1, got {num_worlds}, "
                             f"{num_operators}, {session_trials}")
        self.num_worlds = int(num_worlds)
        self.num_operators = int(num_operators)
        self.max_experience = max(int(session_trials) // self.num_operators, 1)
        dev = torch.device(device)
        plan = plan_for_task(task)
        # the recording's generators: seed + 1 draws the people, seed + 2 their actions (so a trial with the
        # same start, person and experience is the recorded one); seed + 3 the experience, which a session counts
        people_gen = torch.Generator(device=dev).manual_seed(seed + 1)
        self.people = sample_operators(family, self.num_operators,
                                       (len(plan.wiggle_axes), len(plan.tilt_axes), len(plan.press_dirs)), people_gen, dev)
        self._gen = torch.Generator(device=dev).manual_seed(seed + 2)
        self._experience_gen = torch.Generator(device=dev).manual_seed(seed + 3)
        device_model = TeachDeviceModel.from_bounds(task.force_limit, task.torque_limit, device=dev)
        self._agent = HumanLikeDemonstrator(plan, device_model, self.num_worlds, self._gen,
                                            demonstrator or DemonstratorConfig(), device=dev)
        self._device = dev
        self._recorded = None
        if recorded is not None:
            ops, done = (torch.as_tensor(t, device=dev) for t in recorded)
            if ops.ndim != 1 or ops.shape != done.shape or len(ops) == 0:
                raise ValueError(f"recorded must be two matching non-empty (M,) tensors, got {tuple(ops.shape)}, "
                                 f"{tuple(done.shape)}")
            if int(ops.min()) < 0 or int(ops.max()) >= self.num_operators or bool((done < 0).any()):
                raise ValueError(f"recorded person ids must lie in [0, {self.num_operators}) and experience >= 0")
            self._recorded = (ops.long(), done.float())
        self._trials = 0
        self._begin = True

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """New trials in every world; they begin at the poses of the next :meth:`act` (the start poses)."""
        if mask is not None:
            raise ValueError("TeacherPolicy resets all worlds at once (mask must be None)")
        self._begin = True

    def act(self, x: torch.Tensor, x_dot: torch.Tensor, f_h_prev: torch.Tensor) -> torch.Tensor:
        """The operators' wrench (B, 6) [N, N m] for the pose ``x`` (B, 7) and twist ``x_dot`` (B, 6)."""
        if self._begin:
            B = self.num_worlds
            worlds = torch.arange(B, device=self._device)
            if self._recorded is None:
                operators = (worlds + self._trials) % self.num_operators
                experience = torch.randint(0, self.max_experience, (B,), generator=self._experience_gen,
                                           device=self._device)
            else:
                pick = torch.randint(0, len(self._recorded[0]), (B,), generator=self._experience_gen, device=self._device)
                operators, experience = self._recorded[0][pick], self._recorded[1][pick]
            self._agent.begin(worlds, x.to(self._device), self.people.take(operators), experience)
            self._trials += B
            self._begin = False
        return self._agent.act(x, x_dot)


def recorded_people(dataset: str | os.PathLike, mask: str | None = "train") -> tuple[torch.Tensor, torch.Tensor]:
    """``(operators, experience)`` of a dataset's demonstrations (``mask``'s): (M,) person ids and (M,) trials
    each person had done before, recovered from the recorded experience ``1 - exp(-n / learning_trials)``."""
    from warp_assembly.demos.dataset import load_demos

    demos = load_demos(dataset, mask=mask).demos
    if not demos or any("id" not in (d.meta.get("operator") or {}) for d in demos):
        raise ValueError(f"{dataset}: recorded_people needs demos of record_demos.py's scripted operators (their "
                         "meta['operator'] with id, experience and learning_trials); a teleoperated set has none")
    people = [d.meta["operator"] for d in demos]
    done = [-p["learning_trials"] * math.log1p(-min(p["experience"], 1.0 - 1e-12)) for p in people]
    return torch.tensor([int(p["id"]) for p in people]), torch.tensor(done)
