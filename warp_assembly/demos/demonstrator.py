"""The batched human-like demonstrator: ``B`` simulated operators steering ``B`` worlds (section 3.2.4).

Each world's operator sees only what a person at the screen sees, the active part's pose ``x`` (B, 7)
and motion ``x_dot`` (B, 6), with a reaction latency (a delay buffer of a few frames) and some
anticipation from the motion it saw; never contact forces. It pushes towards the next waypoint of the
task's :class:`~warp_assembly.demos.plans.IntentPlan` and, when the distance to that waypoint stops
decreasing for a while (a stall), switches to a human strategy drawn from its own preferences:

* ``wiggle``: alternating torques about its preferred axis (stick-slip breaks static friction),
* ``tilt``: tilting the part about a task axis to find the entrance,
* ``backoff``: backing off to the previous waypoint and re-approaching with a fresh estimate,
* ``pause``: letting go of the device (hesitation; also on reaching a waypoint),
* ``press``: pushing along a face direction to seek contact with an edge or face.

The wrench goes through the teach-device model (eq. ``f_h = clip(K d)``, section 3.2.3), so it stays
within the device bounds. Everything is pure torch over the batch; there are no per-world loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from assembly_common.batch import clip_norm
from assembly_common.pose import quat_to_rotvec
from warp_assembly.demos.operators import STRATEGIES, Operators
from warp_assembly.demos.plans import IntentPlan
from warp_assembly.demos.teach_device import TeachDeviceModel

PUSH = 0
MODES = ("push", *STRATEGIES)
_WIGGLE, _TILT, _BACKOFF, _PAUSE, _PRESS = (MODES.index(s) for s in STRATEGIES)


@dataclass
class DemonstratorConfig:
    """Run-wide settings of the demonstrators.

    ``max_latency_s`` bounds the delay buffer; ``trial_force_scale``/``trial_time_scale`` are ranges of
    the per-trial scale of force and of timing (a person is not the same every time); ``frame_dt`` s.
    """

    frame_dt: float = 0.01
    max_latency_s: float = 0.2
    trial_force_scale: tuple = (0.85, 1.15)
    trial_time_scale: tuple = (0.8, 1.25)


class HumanLikeDemonstrator:
    """``B`` operators steering ``B`` worlds. Call :meth:`begin` for worlds starting a trial, then
    :meth:`act` once per frame.

    Args:
        plan: the task's intent plan.
        device_model: the teach device (bounds ``f_h``).
        num_worlds: B.
        generator: torch generator on ``device`` for all per-trial and per-frame randomness.
        config: run-wide settings.
        device: torch device.
    """

    def __init__(self, plan: IntentPlan, device_model: TeachDeviceModel, num_worlds: int, generator: torch.Generator,
                 config: DemonstratorConfig | None = None, device: str | torch.device = "cpu"):
        self.plan = plan.to(device)
        self.model = device_model
        self.B = int(num_worlds)
        self.g = generator
        self.cfg = config or DemonstratorConfig()
        self.device = torch.device(device)
        self.bound = device_model.bound.to(self.device)
        B, W, d = self.B, plan.num_waypoints, self.device
        self.L = max(1, int(math.ceil(self.cfg.max_latency_s / self.cfg.frame_dt))) + 1
        self.obs = torch.zeros(self.L, B, 13, device=d)
        self.head = 0
        self.op: Operators | None = None
        self.latency = torch.zeros(B, dtype=torch.long, device=d)
        self.experience = torch.zeros(B, device=d)
        self.force_scale = torch.ones(B, device=d)
        self.time_scale = torch.ones(B, device=d)
        self.wp = torch.zeros(B, dtype=torch.long, device=d)
        self.offset = torch.zeros(B, W, 6, device=d)
        self.mode = torch.zeros(B, dtype=torch.long, device=d)
        self.timer = torch.zeros(B, device=d)
        self.tilt = torch.zeros(B, 3, device=d)
        self.phase = torch.zeros(B, device=d)
        self.t = torch.zeros(B, device=d)
        self.best = torch.full((B,), float("inf"), device=d)
        self.stall = torch.zeros(B, device=d)
        self.noise = torch.zeros(B, 6, device=d)
        self.strategies_used = torch.zeros(B, len(MODES), device=d)

    # ------------------------------------------------------------------ trials
    def begin(self, worlds: torch.Tensor, x0: torch.Tensor, operators: Operators, experience: torch.Tensor) -> None:
        """Start a trial in ``worlds`` (n,) at poses ``x0`` (n, 7) with ``operators`` (n rows) whose
        ``experience`` (n,) is the number of trials each person has already done."""
        n = int(worlds.shape[0])
        if n == 0:
            return
        if tuple(x0.shape) != (n, 7):
            raise ValueError(f"x0 must have shape ({n}, 7), got {tuple(x0.shape)}")
        w, d = worlds.to(self.device), self.device
        if self.op is None:
            self.op = operators.take(torch.zeros(self.B, dtype=torch.long, device=operators.force_level.device))
        for name, value in operators.__dict__.items():
            getattr(self.op, name)[w] = value.to(d)
        exp = experience.to(d, torch.float32)
        self.experience[w] = 1.0 - torch.exp(-exp / operators.learning_trials.to(d))
        self.latency[w] = (operators.latency_s.to(d) / self.cfg.frame_dt).round().long().clamp(0, self.L - 1)
        self.force_scale[w] = self._uniform(n, self.cfg.trial_force_scale)
        # experience makes people quicker (Fig. 5.2): shorter stalls, pauses and strategy bouts
        self.time_scale[w] = self._uniform(n, self.cfg.trial_time_scale) * (1.0 - 0.5 * self.experience[w])
        self.offset[w] = self._jitter(n)
        self.wp[w] = 0
        self.mode[w] = PUSH
        self.timer[w] = 0.0
        self.tilt[w] = 0.0
        self.phase[w] = 2 * math.pi * torch.rand(n, generator=self.g, device=d)
        self.t[w] = 0.0
        self.best[w] = float("inf")
        self.stall[w] = 0.0
        self.noise[w] = 0.0
        self.strategies_used[w] = 0.0
        o = torch.zeros(n, 13, device=d)
        o[:, :7] = x0.to(d)
        self.obs[:, w] = o

    def _uniform(self, n: int, rng: tuple) -> torch.Tensor:
        return rng[0] + (rng[1] - rng[0]) * torch.rand(n, generator=self.g, device=self.device)

    def _jitter(self, n: int) -> torch.Tensor:
        u = 2 * torch.rand(n, *self.plan.jitter.shape, generator=self.g, device=self.device) - 1
        return u * self.plan.jitter

    # ------------------------------------------------------------------ per frame
    def act(self, x: torch.Tensor, x_dot: torch.Tensor) -> torch.Tensor:
        """The operators' wrench ``f_h`` (B, 6) [N, N m] in A_o for the observed pose ``x`` (B, 7) and
        twist ``x_dot`` (B, 6) of this frame (seen with each operator's latency)."""
        if self.op is None:
            raise RuntimeError("call begin() for the worlds before act()")
        if tuple(x.shape) != (self.B, 7) or tuple(x_dot.shape) != (self.B, 6):
            raise ValueError(f"expected x ({self.B}, 7) and x_dot ({self.B}, 6), got {tuple(x.shape)} and {tuple(x_dot.shape)}")
        op, plan, B, dt = self.op, self.plan, self.B, self.cfg.frame_dt
        ar = torch.arange(B, device=self.device)
        self.head = (self.head + 1) % self.L
        self.obs[self.head] = torch.cat([x, x_dot], 1).to(self.device)
        # flat gather: advanced indexing over two dims of the 3-D buffer is ~1000x slower in torch
        seen = self.obs.view(-1, 13)[((self.head - self.latency) % self.L) * B + ar]
        lead = (op.anticipation * self.latency.float() * dt)[:, None]
        p = seen[:, :3] + lead * seen[:, 7:10]
        rv = quat_to_rotvec(seen[:, 3:7]) + lead * seen[:, 10:13]

        target = plan.waypoints[self.wp] + self.offset[ar, self.wp]
        e_p = target[:, :3] - p
        e_r = target[:, 3:] - rv  # small-angle error in O (targets and tilts stay below ~0.3 rad)
        err = torch.cat([e_p, e_r], 1)

        # moving on: the current waypoint is reached (components within tolerance), maybe after a pause
        last = self.wp >= plan.num_waypoints - 1
        reached = (err.abs() <= plan.tolerance[self.wp]).all(1) & ~last & (self.mode == PUSH)
        self.wp = self.wp + reached.long()
        self.best = torch.where(reached, float("inf"), self.best)
        hesitate = reached & (self._rand() < op.hesitation * (1 - 0.6 * self.experience))
        self._start_mode(hesitate, _PAUSE, op.pause_time)

        # stall: distance to the waypoint has not improved by 2 % of the task scale within a window
        dist = e_p.norm(dim=1) + plan.rot_scale * e_r.norm(dim=1)
        improved = dist < self.best - 0.02 * plan.scale
        self.best = torch.where(improved, dist, self.best)
        self.stall = torch.where(improved | (self.mode != PUSH), 0.0, self.stall + dt)
        stalled = self.stall >= op.stall_window * self.time_scale
        self._choose_strategy(stalled)

        # servo towards the waypoint: a person's learned feel (force per speed) over a response time
        target_rv = target[:, 3:] + torch.where((self.mode == _TILT)[:, None], self.tilt, 0.0)
        e_r = target_rv - rv
        stiff = plan.stiffness[self.wp]
        k_lin = (plan.feel_lin / op.response_time)[:, None]
        k_rot = (plan.feel_rot / op.rot_response_time)[:, None]
        f_level = op.force_level * self.bound[0] * self.force_scale
        t_level = op.torque_level * self.bound[3] * self.force_scale
        f = clip_norm(k_lin * stiff[:, :3] * e_p, f_level)
        tau = clip_norm(k_rot * stiff[:, 3:] * e_r, t_level)

        wiggling = (self.mode == _WIGGLE)[:, None]
        arg = 2 * math.pi * op.wiggle_freq * self.t + self.phase
        wave = torch.tanh(2.5 * torch.sin(arg))  # between a sine and a square wave, like a hand's rhythm
        w_axis = plan.wiggle_axes[op.wiggle_axis] * op.wiggle_sign[:, None]
        tau = tau + torch.where(wiggling, (op.wiggle_amp * self.bound[3] * wave)[:, None] * w_axis, 0.0)
        pressing = (self.mode == _PRESS)[:, None]
        f = f + torch.where(pressing, (op.press_force * self.bound[0])[:, None] * plan.press_dirs[op.press_dir], 0.0)

        # a hand deflecting one axis of the device also deflects a neighbour a little
        c = op.cross_coupling[:, None]
        f = f + c * f[:, [2, 0, 1]]

        decay = (dt / op.noise_time)[:, None]
        self.noise = (1 - decay) * self.noise + torch.sqrt(2 * decay) * torch.randn(B, 6, generator=self.g, device=self.device)
        f_h = torch.cat([f, tau], 1) + op.noise[:, None] * self.bound * self.noise
        f_h = torch.where((self.mode == _PAUSE)[:, None], 0.0, f_h)

        self.timer = (self.timer - dt).clamp_min(0.0)
        done = (self.mode != PUSH) & (self.timer <= 0)
        self.mode = torch.where(done, PUSH, self.mode)
        self.best = torch.where(done, float("inf"), self.best)
        self.t = self.t + dt
        return self.model(f_h / self.bound)

    def _rand(self) -> torch.Tensor:
        return torch.rand(self.B, generator=self.g, device=self.device)

    def _start_mode(self, mask: torch.Tensor, mode: int, duration: torch.Tensor) -> None:
        scale = self.time_scale * (0.6 + 0.8 * self._rand())
        self.mode = torch.where(mask, mode, self.mode)
        self.timer = torch.where(mask, duration * scale, self.timer)
        self.strategies_used[:, mode] += mask.float()

    def _choose_strategy(self, stalled: torch.Tensor) -> None:
        op = self.op
        choice = torch.multinomial(op.strategy_weights, 1, generator=self.g)[:, 0] + 1
        choice = torch.where(stalled, choice, PUSH)
        self.stall = torch.where(stalled, 0.0, self.stall)
        for mode, duration in ((_WIGGLE, op.wiggle_time), (_TILT, op.tilt_time), (_PAUSE, op.pause_time),
                               (_PRESS, op.press_time)):
            self._start_mode(choice == mode, mode, duration)
        # a tilt search goes mostly the person's preferred way, sometimes the other
        flip = torch.where(self._rand() < 0.25, -1.0, 1.0)
        amount = self.plan.tilt_amplitude * (0.5 + self._rand())
        tilt = self.plan.tilt_axes[op.tilt_axis] * (op.tilt_sign * flip * amount)[:, None]
        self.tilt = torch.where((choice == _TILT)[:, None], tilt, self.tilt)
        back = choice == _BACKOFF
        self.strategies_used[:, _BACKOFF] += back.float()
        self.wp = torch.where(back, (self.wp - 1).clamp_min(0), self.wp)
        self.offset = torch.where(back[:, None, None], self._jitter(self.B), self.offset)
        self.best = torch.where(stalled, float("inf"), self.best)
