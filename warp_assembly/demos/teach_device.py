"""The teach device (thesis section 3.2.3): a 3D controller's displacement mapped to the wrench ``f_h``.

A 3D controller reports a 6-D displacement from its resting position, ``d = [x, y, z, rx, ry, rz]``,
normalised to ``[-1, 1]``. A linear 6-D stiffness ``K`` maps it to ``f_h = K d``, clipped to
``|f_h| <= bound`` componentwise (thesis default for the toy task: 34 N and 3.4 N m) and applied to the
active part in A_o. Input devices only produce ``d`` (plus operator events); the mapping lives in
:class:`TeachDeviceModel` so that every device feels the same.

Devices: :class:`FakeDevice` replays a script (tests, headless runs), :class:`SpaceMouseDevice` reads a
3Dconnexion SpaceMouse via ``pyspacemouse`` (extra ``spacemouse``), :class:`KeyboardDevice` is a
latching keyboard fallback reading a terminal.
"""

from __future__ import annotations

import os
import select
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import IO, Any, Protocol

import numpy as np
import torch

EVENTS = ("abort", "quit")  # abort: discard the current demonstration; quit: end the session


def displacement_to_wrench(
    displacement: torch.Tensor, stiffness: torch.Tensor, bound: torch.Tensor, deadband: float = 0.0
) -> torch.Tensor:
    """Teach-device wrench ``f_h = clip(K d, -bound, bound)`` (section 3.2.3).

    Args:
        displacement: ``(B, 6)`` device displacement ``d`` from rest, normalised; values outside
            ``[-1, 1]`` are clamped (devices overshoot slightly).
        stiffness: ``(6, 6)`` linear stiffness ``K`` [N, N m per unit displacement].
        bound: ``(6,)`` componentwise bound of ``f_h`` [N, N m].
        deadband: displacements with ``|d_i| < deadband`` give zero; the rest is rescaled so ``f_h``
            stays continuous and full displacement still reaches ``K``.

    Returns:
        ``(B, 6)`` wrench ``f_h = [f_x, f_y, f_z, t_x, t_y, t_z]`` in A_o [N, N m].
    """
    if displacement.ndim != 2 or displacement.shape[1] != 6:
        raise ValueError(f"expected displacement of shape (B, 6), got {tuple(displacement.shape)}")
    if not torch.isfinite(displacement).all():
        raise ValueError("displacement has non-finite values")
    if not 0.0 <= deadband < 1.0:
        raise ValueError(f"deadband must be in [0, 1), got {deadband}")
    d = displacement.clamp(-1.0, 1.0)
    if deadband > 0:
        d = torch.sign(d) * ((d.abs() - deadband).clamp_min(0.0) / (1.0 - deadband))
    f_h = d @ stiffness.T
    return torch.maximum(torch.minimum(f_h, bound), -bound)


@dataclass
class TeachDeviceModel:
    """Linear 6-D stiffness with bounds: device displacement ``(B, 6)`` -> ``f_h`` ``(B, 6)`` in A_o.

    Attributes:
        stiffness: ``(6, 6)`` ``K`` [N, N m per unit displacement].
        bound: ``(6,)`` ``|f_h|`` bound [N, N m].
        deadband: normalised displacement ignored around rest.
    """

    stiffness: torch.Tensor
    bound: torch.Tensor
    deadband: float = 0.0

    def __post_init__(self) -> None:
        if tuple(self.stiffness.shape) != (6, 6):
            raise ValueError(f"expected stiffness of shape (6, 6), got {tuple(self.stiffness.shape)}")
        if tuple(self.bound.shape) != (6,) or bool((self.bound <= 0).any()):
            raise ValueError(f"expected a positive bound of shape (6,), got {self.bound.tolist()}")

    @classmethod
    def from_bounds(
        cls,
        force_max: float = 34.0,
        torque_max: float = 3.4,
        *,
        gain: float = 1.0,
        axis_signs: Sequence[float] = (1.0,) * 6,
        deadband: float = 0.0,
        device: str | torch.device = "cpu",
    ) -> TeachDeviceModel:
        """Diagonal ``K`` reaching the bound at ``1 / gain`` of full displacement (thesis: 34 N, 3.4 N m).

        ``axis_signs`` ``(6,)`` flips device axes whose sense differs from A_o's.
        """
        if force_max <= 0 or torque_max <= 0 or gain <= 0:
            raise ValueError(f"bounds and gain must be > 0, got {force_max}, {torque_max}, {gain}")
        signs = torch.as_tensor(axis_signs, dtype=torch.float32, device=device)
        if tuple(signs.shape) != (6,) or not bool((signs.abs() == 1).all()):
            raise ValueError(f"axis_signs must be six values of +-1, got {list(axis_signs)}")
        bound = torch.tensor([force_max] * 3 + [torque_max] * 3, dtype=torch.float32, device=device)
        return cls(stiffness=torch.diag(gain * bound * signs), bound=bound, deadband=deadband)

    def __call__(self, displacement: torch.Tensor) -> torch.Tensor:
        """``(B, 6)`` or ``(6,)`` displacement -> ``f_h`` of the same shape [N, N m]."""
        d = torch.as_tensor(displacement, dtype=self.stiffness.dtype, device=self.stiffness.device)
        single = d.ndim == 1
        f_h = displacement_to_wrench(d.reshape(1, -1) if single else d, self.stiffness, self.bound, self.deadband)
        return f_h[0] if single else f_h

    def to_dict(self) -> dict:
        """JSON-ready parameters, for a demonstration's operator metadata."""
        return {"stiffness": self.stiffness.tolist(), "bound": self.bound.tolist(), "deadband": self.deadband}


@dataclass(frozen=True)
class DeviceReading:
    """One poll of an input device.

    Attributes:
        displacement: ``(6,)`` ``[x, y, z, rx, ry, rz]`` from rest, normalised to ``[-1, 1]``.
        events: operator events since the previous poll, a subset of ``EVENTS``.
    """

    displacement: np.ndarray
    events: frozenset[str] = field(default_factory=frozenset)


class InputDevice(Protocol):
    """What the teleoperation session polls once per frame."""

    name: str

    def read(self) -> DeviceReading:
        """Current displacement and the events since the last read; never blocks."""
        ...

    def rest(self) -> None:
        """Return to rest before a new attempt.

        A latching device (the keyboard) would otherwise carry the last attempt's push into the next
        one, which then starts recording before the operator has seen its start pose; sprung devices
        and scripts rest on their own, so theirs does nothing.
        """
        ...

    def close(self) -> None:
        """Release the device (idempotent)."""
        ...


class FakeDevice:
    """Replays scripted displacements, one row per read; then reads zero with a ``quit`` event.

    Args:
        displacements: ``(N, 6)`` normalised displacements.
        events: frame index -> events emitted with that frame's reading.
    """

    name = "fake"

    def __init__(self, displacements: np.ndarray, events: Mapping[int, Sequence[str]] | None = None):
        self._script = np.asarray(displacements, dtype=np.float64)
        if self._script.ndim != 2 or self._script.shape[1] != 6:
            raise ValueError(f"expected displacements of shape (N, 6), got {self._script.shape}")
        self._events = {int(k): frozenset(v) for k, v in (events or {}).items()}
        for ev in self._events.values():
            _check_events(ev)
        self.reads = 0

    def read(self) -> DeviceReading:
        i = self.reads
        self.reads += 1
        if i >= len(self._script):
            return DeviceReading(np.zeros(6), frozenset({"quit"}))
        return DeviceReading(self._script[i].copy(), self._events.get(i, frozenset()))

    def rest(self) -> None:
        """Nothing: the script says where the device is."""

    def close(self) -> None:
        pass


# Latching keyboard layout: a terminal reports key presses but no releases, so each press moves an
# axis one step and space returns to rest.
KEYMAP = {
    "d": (0, 1.0), "a": (0, -1.0),  # x
    "w": (1, 1.0), "s": (1, -1.0),  # y
    "r": (2, 1.0), "f": (2, -1.0),  # z
    "l": (3, 1.0), "j": (3, -1.0),  # rotation about x
    "i": (4, 1.0), "k": (4, -1.0),  # rotation about y
    "o": (5, 1.0), "u": (5, -1.0),  # rotation about z
}  # fmt: skip
KEY_EVENTS = {"b": "abort", "q": "quit", "\x1b": "quit"}
KEY_REST = " "
AXIS_NAMES = ("x", "y", "z", "rx", "ry", "rz")


class KeyboardMapper:
    """Keys -> latched displacement: each press of a ``KEYMAP`` key moves its axis by ``step``."""

    def __init__(self, step: float = 0.25):
        if not 0 < step <= 1:
            raise ValueError(f"step must be in (0, 1], got {step}")
        self.step = step
        self._d = np.zeros(6)
        self._events: set[str] = set()

    def feed(self, chars: str) -> None:
        """Apply typed characters in order; unknown keys are ignored.

        Esc quits, but an escape sequence (an arrow or function key: Esc, then ``[`` or ``O``, up to
        its final byte, all in one read) is an unknown key: reaching for the arrows must not end a session.
        """
        i = 0
        while i < len(chars):
            c = chars[i]
            i += 1
            if c == "\x1b" and i < len(chars) and chars[i] in "[O":
                i += 1
                while i < len(chars) and not "\x40" <= chars[i] <= "\x7e":
                    i += 1
                i += 1  # the final byte
                continue
            if c in KEYMAP:
                axis, sign = KEYMAP[c]
                self._d[axis] = np.clip(self._d[axis] + sign * self.step, -1.0, 1.0)
            elif c == KEY_REST:
                self._d[:] = 0.0
            elif c in KEY_EVENTS:
                self._events.add(KEY_EVENTS[c])
                if KEY_EVENTS[c] == "abort":
                    self._d[:] = 0.0

    def reading(self) -> DeviceReading:
        """Current displacement and the events fed since the previous call."""
        events, self._events = frozenset(self._events), set()
        return DeviceReading(self._d.copy(), events)

    def rest(self) -> None:
        """Zero the latched displacement; events not yet read are kept."""
        self._d[:] = 0.0


class KeyboardDevice:
    """Keyboard fallback: reads keys from a terminal (cbreak mode, non-blocking) into a KeyboardMapper.

    Keys: a/d, s/w, f/r move x, y, z; j/l, k/i, u/o rotate about x, y, z; space rests; b aborts the
    demonstration; q or Esc quits.
    """

    name = "keyboard"

    def __init__(self, stream: IO[str] | None = None, step: float = 0.25):
        self._fd = (stream or sys.stdin).fileno()
        self._mapper = KeyboardMapper(step)
        self._saved = None
        if os.isatty(self._fd):
            import termios
            import tty

            self._saved = termios.tcgetattr(self._fd)
            tty.setcbreak(self._fd)

    @property
    def step(self) -> float:
        """Displacement added per key press (normalised)."""
        return self._mapper.step

    def read(self) -> DeviceReading:
        while select.select([self._fd], [], [], 0.0)[0]:
            chunk = os.read(self._fd, 1024)
            if not chunk:  # end of input behaves like quitting
                self._mapper.feed("q")
                break
            self._mapper.feed(chunk.decode("utf-8", errors="ignore"))
        return self._mapper.reading()

    def rest(self) -> None:
        """Zero the latched displacement (keys already typed but not read still apply)."""
        self._mapper.rest()

    def close(self) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
            self._saved = None


class SpaceMouseDevice:
    """A 3Dconnexion SpaceMouse through ``pyspacemouse`` (``pip install 'compliant-assembly[spacemouse]'``).

    Args:
        axes: the six ``pyspacemouse`` state fields read as ``[x, y, z, rx, ry, rz]``; device models
            differ, so this (with ``TeachDeviceModel``'s ``axis_signs``) is configurable.
        button_events: event emitted when each button is pressed (button 0, button 1, ...).
    """

    name = "spacemouse"

    def __init__(
        self,
        axes: Sequence[str] = ("x", "y", "z", "roll", "pitch", "yaw"),
        button_events: Sequence[str] = ("abort", "quit"),
    ):
        try:
            import pyspacemouse
        except ImportError as err:
            raise ImportError(
                "SpaceMouseDevice needs pyspacemouse: pip install 'compliant-assembly[spacemouse]' "
                "(and the hidapi library, e.g. apt-get install libhidapi-dev); or use the keyboard device"
            ) from err
        if len(axes) != 6:
            raise ValueError(f"expected six axis names, got {list(axes)}")
        _check_events(button_events)
        self._lib = pyspacemouse
        self._axes = tuple(axes)
        self._button_events = tuple(button_events)
        self._handle: Any = pyspacemouse.open()
        if not self._handle:
            raise RuntimeError("pyspacemouse found no SpaceMouse: is it plugged in and readable (udev rules)?")
        self._pressed = np.zeros(len(self._button_events), dtype=bool)

    @property
    def button_events(self) -> tuple[str, ...]:
        """The event each button emits, by button index."""
        return self._button_events

    def read(self) -> DeviceReading:
        reader = self._handle if hasattr(self._handle, "read") else self._lib
        state = reader.read()
        d = np.clip([float(getattr(state, a)) for a in self._axes], -1.0, 1.0)
        buttons = np.zeros(len(self._button_events), dtype=bool)
        raw = getattr(state, "buttons", None)
        raw = list(getattr(state, "button", []) if raw is None else raw)[: len(buttons)]
        buttons[: len(raw)] = np.asarray(raw, dtype=bool)
        events = frozenset(e for e, now, was in zip(self._button_events, buttons, self._pressed) if now and not was)
        self._pressed = buttons
        return DeviceReading(d, events)

    def rest(self) -> None:
        """Nothing: the cap springs back by itself."""

    def close(self) -> None:
        if self._handle is not None:
            closer = self._handle if hasattr(self._handle, "close") else self._lib
            closer.close()
            self._handle = None


def controls_help(device: InputDevice, model: TeachDeviceModel) -> str:
    """The operator's key map (or button map) for ``device``, with the wrench each input commands.

    Built from ``KEYMAP``/``KEY_EVENTS`` and ``model`` so it cannot drift from what the keys do.
    """
    bound = model.bound.tolist()
    if isinstance(device, KeyboardDevice):
        step = device.step
        # one press on each axis alone, through the deadband and bound, as the session commands it
        per_press = model(step * torch.eye(6)).diagonal().abs().tolist()
        keys = {(axis, sign): key for key, (axis, sign) in KEYMAP.items()}
        lines = [
            (
                f"keyboard teach device: each press adds {step:g} of full deflection to an axis and latches "
                "(a terminal reports no key release)"
            ),
        ]
        for label, axes, unit in (("move  ", range(3), "N"), ("rotate", range(3, 6), "N m")):
            pairs = "   ".join(f"{AXIS_NAMES[a][-1]}: {keys[(a, -1.0)]} - {keys[(a, 1.0)]} +" for a in axes)
            lines.append(f"  {label} {pairs}    ({per_press[axes[0]]:.3g} {unit} per press, bound {bound[axes[0]]:g} {unit})")
        quit_keys = " or ".join("Esc" if k == "\x1b" else k for k, e in KEY_EVENTS.items() if e == "quit")
        abort_key = next(k for k, e in KEY_EVENTS.items() if e == "abort")
        lines.append(
            f"  space: rest    {abort_key}: abort (discard this attempt)    {quit_keys}: quit (kept demonstrations stay saved)"
        )
        return "\n".join(lines)
    if isinstance(device, SpaceMouseDevice):
        buttons = "   ".join(f"button {i}: {e}" for i, e in enumerate(device.button_events))
        return (
            f"SpaceMouse teach device: push and twist the cap (full deflection: {bound[0]:g} N, {bound[3]:g} N m)\n"
            f"  {buttons}    (abort discards this attempt; quit ends the session, kept demonstrations stay saved)"
        )
    return f"{device.name} teach device (bounds {bound[0]:g} N, {bound[3]:g} N m)"


def make_input_device(kind: str, **kwargs: Any) -> InputDevice:
    """``"spacemouse"`` or ``"keyboard"`` device, constructed with ``kwargs``."""
    kinds = {"spacemouse": SpaceMouseDevice, "keyboard": KeyboardDevice}
    if kind not in kinds:
        raise ValueError(f"unknown input device {kind!r}; expected one of {sorted(kinds)}")
    return kinds[kind](**kwargs)


def _check_events(events: Sequence[str]) -> None:
    unknown = set(events) - set(EVENTS)
    if unknown:
        raise ValueError(f"unknown device events {sorted(unknown)}; expected a subset of {EVENTS}")
