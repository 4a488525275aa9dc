"""Compliant frictional point contact, linearised for an implicit step (eq. 3.2-3.6).

For a sample point at offset ``r`` from the centre of mass, penetrating ``d`` > 0 along the contact
normal ``n`` (pointing out of the other body, i.e. the direction the active part is pushed), the force
on the active part at the new (unknown) point velocity ``w' = v' + omega' x r`` is

    f = k_p d n  -  K w',   K = c_n n n^T + c_t (I - n n^T),
    c_n = min(k_p h + k_d ramp(d), k_p d / max(n . w_free, 0))

The ``k_p h`` term is the spring's own change of depth over the step (what makes the step implicit
and unconditionally stable, the role of ODE's CFM, eq. 3.6). The ``min`` is the normal-force floor. ``w_free`` is the
point's velocity in the *contact-free* step (the same implicit system without any contact: momentum,
damping, ``f_h``, coupling), i.e. how fast everything else would pull the point out of the contact. Where
it separates, the point gets at most the normal damping ``k_p d / n . w_free`` that exactly stops that
separation, so its force ``k_p d - c_n n . w'`` cannot turn negative: for a single point this is exact
(with ``A`` the rest of the system, ``lambda' = A (k_p d - c_n n . w_free) / (A + c_n) >= 0``), for several
points it is that bound per point. Without it a contact being pulled away held the part back with up to
``(k_p h + k_d) n . w'`` (measured: a peg on the hole's floor pulled up with 1000 N felt -490 N).
Dissipative: ``c_n >= 0`` always. The previous velocity would not do: a resting contact has ``n . w_prev = 0``
when it is suddenly pulled. ``c_t`` is the tangential damper: very
stiff while sticking and ``mu lambda / |w_t|`` while slipping, from the previous velocity (lagged).
Mapped to the body twist with ``J = [I, -[r]x]`` this adds ``J^T K J`` to the 6x6 system matrix and
``J^T k_p d n`` to its right-hand side; both are returned as 3x3 blocks.
"""

from __future__ import annotations

import warp as wp

# [m/s] below this separating speed the floor cannot bind (k_p d / eps exceeds any c_n in use)
NORMAL_FLOOR_EPS = wp.constant(1.0e-12)


@wp.func
def skew(r: wp.vec3) -> wp.mat33:
    return wp.mat33(0.0, -r[2], r[1], r[2], 0.0, -r[0], -r[1], r[0], 0.0)


@wp.func
def contact_coefficients(
    d: float,
    n: wp.vec3,
    w_prev: wp.vec3,
    w_free: wp.vec3,
    h: float,
    k_p: float,
    k_d: float,
    ramp_depth: float,
    mu: float,
    c_stick: float,
    slip_velocity: float,
) -> wp.vec2:
    """``(c_n, c_t)`` of one penetrating point: ``K = c_n n n^T + c_t (I - n n^T)`` (module docstring)."""
    ramp = wp.min(d / ramp_depth, 1.0)
    vn_prev = wp.dot(w_prev, n)
    # normal-force floor (module docstring): where the contact-free step would separate the point
    # (n . w_free > 0), at most the damping that stops it exactly, so its force stays >= 0; c_n stays >= 0
    # (dissipative, the system SPD) and continuous in w_free (no switch for the tape)
    c_n = wp.min(k_p * h + k_d * ramp, k_p * d / wp.max(wp.dot(w_free, n), NORMAL_FLOOR_EPS))
    lam = k_p * d + k_d * ramp * wp.max(-vn_prev, 0.0)
    wt = w_prev - vn_prev * n
    c_t = wp.min(c_stick, mu * lam / wp.max(wp.length(wt), slip_velocity))
    return wp.vec2(c_n, c_t)


@wp.func
def contact_stiffness(
    d: float,
    n: wp.vec3,
    w_prev: wp.vec3,
    w_free: wp.vec3,
    h: float,
    k_p: float,
    k_d: float,
    ramp_depth: float,
    mu: float,
    c_stick: float,
    slip_velocity: float,
) -> wp.mat33:
    """The 3x3 contact damping ``K`` of one penetrating point (see module docstring)."""
    c = contact_coefficients(d, n, w_prev, w_free, h, k_p, k_d, ramp_depth, mu, c_stick, slip_velocity)
    nn = wp.outer(n, n)
    return c[0] * nn + c[1] * (wp.identity(n=3, dtype=float) - nn)


@wp.func
def block_top_right(K: wp.mat33, r: wp.vec3) -> wp.mat33:
    """Upper-right block ``-K [r]x`` of ``J^T K J`` (the lower-left is its transpose)."""
    return -K * skew(r)


@wp.func
def block_bottom_right(K: wp.mat33, r: wp.vec3) -> wp.mat33:
    """Lower-right block ``-[r]x K [r]x`` of ``J^T K J``."""
    S = skew(r)
    return -S * K * S


@wp.struct
class ImplicitSystem:
    """One world's 6x6 SPD system ``[[P, Q], [Q^T, R]] u' = [b1, b2]`` for the new twist ``u' = [v', w']``."""

    P: wp.mat33
    Q: wp.mat33
    R: wp.mat33
    b1: wp.vec3
    b2: wp.vec3
    u_free: wp.spatial_vector  # the contact-free step's twist (set before contacts are added; the floor's predictor)


@wp.func
def base_system(mass: float, I_world: wp.mat33, d_lin: float, d_rot: float, h: float, v: wp.vec3, w: wp.vec3,
                f: wp.vec3, t: wp.vec3) -> ImplicitSystem:
    """Mass, damping (eq. 3.7) and command wrench: ``(M/h + D) u' = M u / h + f_h``."""
    eye = wp.identity(n=3, dtype=float)
    s = ImplicitSystem()
    s.P = eye * (mass / h + d_lin)
    s.Q = wp.mat33(0.0)
    s.R = I_world / h + eye * d_rot
    s.b1 = v * (mass / h) + f
    s.b2 = I_world * w / h + t
    return s


@wp.func
def add_point_contact(s: ImplicitSystem, d: float, n: wp.vec3, r: wp.vec3, w_prev: wp.vec3, h: float, k_p: float,
                      k_d: float, ramp_depth: float, mu: float, c_stick: float, slip_velocity: float) -> ImplicitSystem:
    """``s`` plus one penetrating sample's ``J^T K J`` and ``J^T k_p d n`` (module docstring).

    With ``K = c_t I + (c_n - c_t) n n^T`` and ``m = r x n`` the blocks are rank-one updates of closed
    forms: ``K``, ``-K [r]x = -c_t [r]x + (c_n - c_t) n m^T`` and
    ``-[r]x K [r]x = c_t (|r|^2 I - r r^T) + (c_n - c_t) m m^T`` (no 3x3 products on the hot path).
    """
    w_free = wp.spatial_top(s.u_free) + wp.cross(wp.spatial_bottom(s.u_free), r)
    c = contact_coefficients(d, n, w_prev, w_free, h, k_p, k_d, ramp_depth, mu, c_stick, slip_velocity)
    ct = c[1]
    dc = c[0] - c[1]
    eye = wp.identity(n=3, dtype=float)
    m = wp.cross(r, n)
    fk = n * (k_p * d)
    out = ImplicitSystem()
    out.P = s.P + ct * eye + dc * wp.outer(n, n)
    out.Q = s.Q - ct * skew(r) + dc * wp.outer(n, m)
    out.R = s.R + ct * (wp.dot(r, r) * eye - wp.outer(r, r)) + dc * wp.outer(m, m)
    out.b1 = s.b1 + fk
    out.b2 = s.b2 + wp.cross(r, fk)
    out.u_free = s.u_free
    return out


@wp.func
def solve_blocks(P: wp.mat33, Q: wp.mat33, R: wp.mat33, b1: wp.vec3, b2: wp.vec3) -> wp.spatial_vector:
    """Solve ``[[P, Q], [Q^T, R]] u = [b1, b2]`` (SPD) by its Schur complement in 3x3 blocks."""
    Pinv = wp.inverse(P)
    S = R - wp.transpose(Q) * Pinv * Q
    u2 = wp.inverse(S) * (b2 - wp.transpose(Q) * (Pinv * b1))
    u1 = Pinv * (b1 - Q * u2)
    return wp.spatial_vector(u1, u2)


@wp.func
def integrate_pose(p: wp.vec3, q: wp.quat, v: wp.vec3, w: wp.vec3, h: float) -> wp.transform:
    """Advance a pose by the world-frame twist ``(v, w)`` over ``h`` seconds (exact rotation)."""
    angle = wp.length(w) * h
    # sin(angle/2)/|w| by its series near zero: no branch to identity, so the adjoint stays alive at w = 0
    s = h * 0.5 * (1.0 - angle * angle / 24.0)
    if angle > 1.0e-4:
        s = wp.sin(0.5 * angle) / wp.length(w)
    dq = wp.quat(w[0] * s, w[1] * s, w[2] * s, wp.cos(0.5 * angle))
    return wp.transform(p + v * h, wp.normalize(dq * q))
