"""Contact stability of FDCC force control on the simulated arm: run classification and the linear theory.

A force-controlled robot pressing on a surface is judged from its force and gap traces (:func:`classify`); the
theoretical gain limit (:func:`theory_gain_limit`) linearises the same closed loop in contact: the controller
moves its command by ``g (f - f^d)`` per cycle (``g = K_P dt^2 Lambda^-1_zz``, eq. 4.8/4.10 through the
virtual model), the command waits one cycle, then the servo ramps to it (:func:`~fdcc_batched.plant.servo.servo_step`),
and the sensor reads ``k (h - z) - c z_dot``. With an ideal servo and no damping this is
``z_{k+1} = z_k - a z_{k-1}`` (``a = g k``), stable iff ``a < 1``.
"""

from __future__ import annotations

import numpy as np
import torch

from .servo import ServoConfig, ServoState, servo_step

CLASSES = ("stable", "settling", "unstable", "no_contact")


def classify(f_z: np.ndarray, gap: np.ndarray, target: float, tol: float, window: int) -> np.ndarray:
    """Class index into :data:`CLASSES` per robot from its pressing force ``f_z`` ``(T, B)`` (N) and gap ``(T, B)`` (m).

    ``window`` is the number of final cycles judged.
    """
    T = f_z.shape[0]
    window = max(2, min(window, T // 2))
    touched = (gap < 0).any(0)
    first = np.where(touched, np.argmax(gap < 0, axis=0), T)
    err = f_z - target
    tail = np.abs(err[-window:])
    settled = touched & np.isfinite(f_z).all(0) & (tail.max(0) < tol)
    # bounced: out of contact again in the second half of the time after the first touch
    t = np.arange(T)[:, None]
    bounced = ((gap >= 0) & (t >= (first + T) // 2)).any(0) & touched
    # oscillating without decay: the error changes sign in the final window and the second half of that window
    # is not smaller than the first
    half = window // 2
    sign_changes = (np.diff(np.sign(err[-window:]), axis=0) != 0).sum(0)
    growing = np.abs(err[-half:]).max(0) >= 0.7 * np.abs(err[-window:-half]).max(0)
    oscillating = (sign_changes >= 2) & growing & (tail.max(0) >= tol)
    # a settling robot approaches the target: its error shrinks over the window (a stuck or runaway one does not)
    approaching = np.abs(err[-1]) < np.abs(err[-window])
    unstable = touched & ~settled & (~np.isfinite(f_z).all(0) | bounced | oscillating | ~approaching)
    cls = np.full(f_z.shape[1], CLASSES.index("settling"))
    cls[settled] = CLASSES.index("stable")
    cls[unstable] = CLASSES.index("unstable")
    cls[~touched] = CLASSES.index("no_contact")
    return cls


def largest_stable(cls: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """Per stiffness column of ``cls`` ``(G, S)`` (gains ascending): the largest stable gain below the smallest
    unstable one (nan if none)."""
    out = np.full(cls.shape[1], np.nan)
    for s in range(cls.shape[1]):
        bad = np.nonzero(cls[:, s] == CLASSES.index("unstable"))[0]
        limit = bad[0] if len(bad) else len(gains)
        ok = np.nonzero(cls[:limit, s] == CLASSES.index("stable"))[0]
        if len(ok):
            out[s] = gains[ok[-1]]
    return out


def cycle_matrix(g: float, k: float, c: float, period: float, servo: ServoConfig) -> np.ndarray:
    """One control cycle of the contact loop linearised in contact, as a 4x4 matrix on
    ``(z, z_dot, z_set, z_cmd)`` (tool height, its velocity, servo set point, the command in transit).

    The controller moves its command by ``g (f - f^d)`` per cycle (``g = K_P dt^2 Lambda^-1_zz``), the sensor reads
    ``f = k (h - z) - c z_dot`` (pressing force), the command in transit starts the servo's ramp next cycle
    (one cycle of latency). The servo part is evaluated with :func:`servo_step` itself on unit vectors.
    """
    if servo.latency_cycles != 1:
        raise ValueError(f"the linear model assumes latency_cycles = 1, got {servo.latency_cycles}")
    A = np.zeros((4, 4))
    big = torch.full((1,), 1e9, dtype=torch.float64)
    for j in range(4):
        s = np.eye(4)[j]
        force = -k * s[0] - c * s[1]  # deviation of the pressing force
        cmd = s[3] + g * force  # e = f^d - f: a larger pressing force pulls the command back up
        st = ServoState(q=torch.tensor([[s[0]]]), q_dot=torch.tensor([[s[1]]]), q_set=torch.tensor([[s[2]]]),
                      pending=torch.tensor([[[s[3]]]]))
        st = servo_step(st, torch.tensor([[cmd]]), period, servo, -big, big, big)
        A[:, j] = [float(st.q), float(st.q_dot), float(st.q_set), float(st.pending[0, 0, 0])]
    return A


def theory_gain_limit(k: float, c: float, period: float, servo: ServoConfig, hi: float = 1e3) -> float:
    """Largest loop gain ``g`` (m/N per cycle) with spectral radius of :func:`cycle_matrix` below 1, by bisection."""
    def stable(g):
        return np.abs(np.linalg.eigvals(cycle_matrix(g, k, c, period, servo))).max() < 1.0

    lo, up = 0.0, hi / k
    for _ in range(60):
        mid = 0.5 * (lo + up)
        lo, up = (mid, up) if stable(mid) else (lo, mid)
    return lo
