"""Differentiable rollouts of the assembly simulator through ``wp.Tape`` (issue 2, "differentiable path").

The fused ``frame_kernel`` keeps each world's state in registers and overwrites it in place, which
``wp.Tape`` cannot replay. This layout computes the same linearly implicit step (eq. 3.2-3.7, the
@wp.func's of ``contact.py``) on the same model (``model.py``: samples, ``StepParams``, start checks, state
import/export) with one launch per stage and a fresh state array per substep:

1. ``base_system_kernel`` (per world): mass/damping terms and the command wrench ``f_h`` start the
   6x6 system ``[[P, Q], [Q^T, R]] u = [b1, b2]`` (``base_system``, and its solution ``u_free``);
2. ``contact_kernel`` (per world and sample point): every penetrating point ``wp.atomic_add``s its
   ``J^T K J`` blocks and spring force; points of clusters that ``cluster_cull_kernel`` found out of
   reach are skipped (the fused kernel's broad phase, as integer flags outside the tape);
3. ``solve_integrate_kernel`` (per world): 3x3-block solve and pose update into the next arrays;
4. ``export_state_kernel`` (``model.py``) records each frame.

On the CPU, launches run their threads in order, so the sums are accumulated in the fused kernel's
order (same clusters, damping first) and the trajectories agree to float32 rounding. What differs from the
fused kernel, and why: a point is a thread here, so ``scatter_point_contact`` accumulates its blocks with
atomics as the explicit products of ``damping_matrix`` where the fused kernel adds
``add_point_contact``'s closed-form rank-one update in registers. One formula for both would be possible
but changes this path's rounding (measured on peg-in-hole: 3e-8 m in x, gradients in the 5th digit), so
the recorded fits and tests keep their numbers. The cull is recomputed every substep (no cluster cache,
whose integer state the tape would have to replay) and there is no coupling.

Warp's automatic adjoint of ``sdf_eval_normal`` is wrong (its dynamic ``for`` loop mutates the running
minimum, which Warp's reverse pass does not replay), so ``sdf_distance_normal`` wraps it with a hand
written adjoint: ``dd/dp = n`` and ``dn/dp`` (the SDF Hessian) by a central difference along the
incoming adjoint, dropped across a CSG seam where the normal jumps.

What is not modelled here: the per-world instability flags of ``AssemblySim`` (a diverging world is
not frozen; check the returned trajectory) and the contact-wrench output.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import torch
import warp as wp

from warp_assembly.geometry.sdf import SdfShape, sdf_eval, sdf_eval_normal
from warp_assembly.sim.contact import (
    base_system,
    block_bottom_right,
    block_top_right,
    damping_matrix,
    integrate_pose,
    point_contact,
    point_velocity,
    solve_blocks,
)
from warp_assembly.sim.model import (
    Samples,
    StepParams,
    check_start_poses,
    contact_geometry,
    export_state_kernel,
    import_state_kernel,
    step_params,
)
from warp_assembly.sim.params import SimParams
from warp_assembly.tasks.base import AssemblyTask

FIT_PARAMETERS = ("mu", "k_p", "d_lin")

# a normal that turns by more than this between the two Hessian probes crossed a CSG seam
SEAM_NORMAL_JUMP = wp.constant(0.1)


@wp.func
def sdf_distance_normal(shape: SdfShape, p: wp.vec3, eps: float) -> wp.vec4:
    """``sdf_eval_normal`` (``(nx, ny, nz, d)``, part frame, m) with a correct adjoint (see module docstring)."""
    return sdf_eval_normal(shape, p, eps)


@wp.func_grad(sdf_distance_normal)
def adj_sdf_distance_normal(shape: SdfShape, p: wp.vec3, eps: float, adj_ret: wp.vec4):
    dn = sdf_eval_normal(shape, p, eps)
    g = wp.vec3(dn[0], dn[1], dn[2]) * adj_ret[3]
    adj_n = wp.vec3(adj_ret[0], adj_ret[1], adj_ret[2])
    la = wp.length(adj_n)
    if la > 0.0:
        # the Hessian is symmetric, so H^T adj_n = H adj_n: one directional difference suffices
        a = adj_n / la
        hp = sdf_eval_normal(shape, p + a * eps, eps)
        hm = sdf_eval_normal(shape, p - a * eps, eps)
        dn_da = wp.vec3(hp[0] - hm[0], hp[1] - hm[1], hp[2] - hm[2]) / (2.0 * eps)
        if wp.length(dn_da) * 2.0 * eps < SEAM_NORMAL_JUMP:
            g = g + dn_da * la
    wp.adjoint[p] += g


@wp.kernel
def base_system_kernel(
    # Model:
    prm: StepParams,
    d_lin: wp.array(dtype=float),
    # Data in:
    f_h_in: wp.array2d(dtype=wp.spatial_vector),
    frame: int,
    body_q_in: wp.array(dtype=wp.transform),
    body_qd_in: wp.array(dtype=wp.spatial_vector),
    # Data out:
    P_out: wp.array(dtype=wp.mat33),
    Q_out: wp.array(dtype=wp.mat33),
    R_out: wp.array(dtype=wp.mat33),
    b1_out: wp.array(dtype=wp.vec3),
    b2_out: wp.array(dtype=wp.vec3),
    u_free_out: wp.array(dtype=wp.spatial_vector),
):
    """Mass, damping (eq. 3.7) and command-wrench part of one world's implicit system (``base_system``, as
    the fused kernel) and its solution ``u_free`` (the contact-free step, the normal-force floor's predictor,
    ``contact.py``), stored so that ``contact_kernel`` can add the points in parallel."""
    tid = wp.tid()
    q = wp.transform_get_rotation(body_q_in[tid])
    qd = body_qd_in[tid]
    fh = f_h_in[frame, tid]
    R = wp.quat_to_matrix(q)
    I_world = R * wp.diag(prm.inertia) * wp.transpose(R)
    sys = base_system(prm.mass, I_world, d_lin[0], prm.d_rot, prm.h, wp.spatial_top(qd), wp.spatial_bottom(qd),
                      wp.spatial_top(fh), wp.spatial_bottom(fh))
    P_out[tid] = sys.P
    Q_out[tid] = sys.Q
    R_out[tid] = sys.R
    b1_out[tid] = sys.b1
    b2_out[tid] = sys.b2
    u_free_out[tid] = solve_blocks(sys.P, sys.Q, sys.R, sys.b1, sys.b2)


@wp.kernel
def cluster_cull_kernel(
    # Model:
    passive: SdfShape,
    active: SdfShape,
    active_samples: Samples,
    passive_samples: Samples,
    # Data in:
    body_q_in: wp.array(dtype=wp.transform),
    # Data out:
    near_out: wp.array2d(dtype=wp.int32),
):
    """``near[world, c] = 1`` when cluster ``c`` (active clusters, then passive ones) may touch the other part."""
    tid, c = wp.tid()
    X = body_q_in[tid]
    p = wp.transform_get_translation(X)
    q = wp.transform_get_rotation(X)
    ca = active_samples.clusters
    near_out[tid, c] = 0
    if c < ca:
        if sdf_eval(passive, p + wp.quat_rotate(q, active_samples.center[c])) < active_samples.radius[c]:
            near_out[tid, c] = 1
    else:
        k = c - ca
        if sdf_eval(active, wp.quat_rotate_inv(q, passive_samples.center[k] - p)) < passive_samples.radius[k]:
            near_out[tid, c] = 1


@wp.func
def scatter_point_contact(
    tid: int,
    j: int,
    d: float,
    n: wp.vec3,
    r: wp.vec3,
    u: wp.spatial_vector,
    prm: StepParams,
    mu: float,
    k_p: float,
    uf: wp.spatial_vector,
    anchor_s_in: wp.array2d(dtype=wp.vec3),
    anchored_in: wp.array2d(dtype=wp.int32),
    P_out: wp.array(dtype=wp.mat33),
    Q_out: wp.array(dtype=wp.mat33),
    R_out: wp.array(dtype=wp.mat33),
    b1_out: wp.array(dtype=wp.vec3),
    b2_out: wp.array(dtype=wp.vec3),
    anchor_s_out: wp.array2d(dtype=wp.vec3),
    anchored_out: wp.array2d(dtype=wp.int32),
):
    """World ``tid``'s system plus its penetrating point ``j`` (depth ``d``, normal ``n``, offset ``r``, body
    twist ``u``, contact-free twist ``uf``): ``contact.point_contact``'s ``J^T K J`` and ``J^T f``,
    accumulated with ``wp.atomic_add`` because every point is its own thread, and its friction anchor for
    the next substep. The blocks are the explicit products ``block_top_right`` / ``block_bottom_right``, not
    the fused kernel's closed-form rank-one update: the two agree to float32 rounding, and taking the closed
    form here would change every recorded gradient in the last digits (see the module docstring)."""
    pc = point_contact(d, n, point_velocity(u, r), point_velocity(uf, r), anchor_s_in[tid, j], anchored_in[tid, j],
                       prm.h, k_p, prm.k_d, prm.ramp_depth, mu, prm.k_t, prm.c_stick, prm.slip_velocity,
                       prm.stick_velocity)
    if pc.stick != 0:
        anchor_s_out[tid, j] = pc.s
        anchored_out[tid, j] = 1
    K = damping_matrix(pc.c_n, pc.c_t, n)
    wp.atomic_add(P_out, tid, K)
    wp.atomic_add(Q_out, tid, block_top_right(K, r))
    wp.atomic_add(R_out, tid, block_bottom_right(K, r))
    wp.atomic_add(b1_out, tid, pc.f)
    wp.atomic_add(b2_out, tid, wp.cross(r, pc.f))


@wp.kernel
def contact_kernel(
    # Model:
    passive: SdfShape,
    active: SdfShape,
    active_samples: Samples,
    passive_samples: Samples,
    prm: StepParams,
    mu: wp.array(dtype=float),
    k_p: wp.array(dtype=float),
    point_cluster: wp.array(dtype=wp.int32),
    # Data in:
    frame: int,
    body_q_in: wp.array(dtype=wp.transform),
    body_qd_in: wp.array(dtype=wp.spatial_vector),
    near_in: wp.array2d(dtype=wp.int32),
    u_free_in: wp.array(dtype=wp.spatial_vector),
    anchor_s_in: wp.array2d(dtype=wp.vec3),
    anchored_in: wp.array2d(dtype=wp.int32),
    # Data out (the blocks accumulated onto base_system_kernel's system; the anchors zeroed before):
    P_out: wp.array(dtype=wp.mat33),
    Q_out: wp.array(dtype=wp.mat33),
    R_out: wp.array(dtype=wp.mat33),
    b1_out: wp.array(dtype=wp.vec3),
    b2_out: wp.array(dtype=wp.vec3),
    contacts_out: wp.array2d(dtype=wp.int32),
    anchor_s_out: wp.array2d(dtype=wp.vec3),
    anchored_out: wp.array2d(dtype=wp.int32),
):
    """One sample point of one world: active samples (in cluster order) first, then passive edge samples;
    anchors (B, points) in the same order, ``anchored`` 1 where the previous substep stored one."""
    tid, j = wp.tid()
    if near_in[tid, point_cluster[j]] == 0:
        return
    X = body_q_in[tid]
    p = wp.transform_get_translation(X)
    q = wp.transform_get_rotation(X)
    u = body_qd_in[tid]
    na = active_samples.points.shape[0]
    if j < na:
        r = wp.quat_to_matrix(q) * active_samples.points[j]
        dn = sdf_distance_normal(passive, p + r, prm.normal_eps)
        if dn[3] < 0.0:
            scatter_point_contact(tid, j, -dn[3], wp.vec3(dn[0], dn[1], dn[2]), r, u, prm, mu[0], k_p[0],
                                  u_free_in[tid], anchor_s_in, anchored_in, P_out, Q_out, R_out, b1_out, b2_out,
                                  anchor_s_out, anchored_out)
            wp.atomic_add(contacts_out, frame, tid, 1)
    else:
        e = passive_samples.points[j - na]
        dn = sdf_distance_normal(active, wp.quat_rotate_inv(q, e - p), prm.normal_eps)
        if dn[3] < 0.0:
            n = -wp.quat_rotate(q, wp.vec3(dn[0], dn[1], dn[2]))
            scatter_point_contact(tid, j, -dn[3], n, e - p, u, prm, mu[0], k_p[0], u_free_in[tid], anchor_s_in,
                                  anchored_in, P_out, Q_out, R_out, b1_out, b2_out, anchor_s_out, anchored_out)
            wp.atomic_add(contacts_out, frame, tid, 1)


@wp.kernel
def solve_integrate_kernel(
    # Model:
    prm: StepParams,
    # Data in:
    P_in: wp.array(dtype=wp.mat33),
    Q_in: wp.array(dtype=wp.mat33),
    R_in: wp.array(dtype=wp.mat33),
    b1_in: wp.array(dtype=wp.vec3),
    b2_in: wp.array(dtype=wp.vec3),
    body_q_in: wp.array(dtype=wp.transform),
    # Data out:
    body_q_out: wp.array(dtype=wp.transform),
    body_qd_out: wp.array(dtype=wp.spatial_vector),
):
    """New twist from the assembled system, then the pose after one substep (into the next arrays)."""
    tid = wp.tid()
    u = solve_blocks(P_in[tid], Q_in[tid], R_in[tid], b1_in[tid], b2_in[tid])
    v = wp.spatial_top(u)
    w = wp.spatial_bottom(u)
    X = body_q_in[tid]
    body_q_out[tid] = integrate_pose(wp.transform_get_translation(X), wp.transform_get_rotation(X), v, w, prm.h)
    body_qd_out[tid] = u


@wp.kernel
def trajectory_loss_kernel(
    # Data in:
    x_in: wp.array3d(dtype=float),
    x_ref_in: wp.array3d(dtype=float),
    rot_weight: float,
    scale: float,
    # Data out:
    loss_out: wp.array(dtype=float),
):
    """``loss += scale (|p - p_ref|^2 + rot_weight min|q -+ q_ref|^2)`` of frame ``t + 1`` of world ``b``."""
    t, b = wp.tid()
    e = wp.vec3(x_in[t + 1, b, 0] - x_ref_in[t + 1, b, 0], x_in[t + 1, b, 1] - x_ref_in[t + 1, b, 1],
                x_in[t + 1, b, 2] - x_ref_in[t + 1, b, 2])
    q = wp.vec4(x_in[t + 1, b, 3], x_in[t + 1, b, 4], x_in[t + 1, b, 5], x_in[t + 1, b, 6])
    q_ref = wp.vec4(x_ref_in[t + 1, b, 3], x_ref_in[t + 1, b, 4], x_ref_in[t + 1, b, 5], x_ref_in[t + 1, b, 6])
    # q and -q are the same rotation: the nearer sign counts
    rot = wp.min(wp.length_sq(q - q_ref), wp.length_sq(q + q_ref))
    wp.atomic_add(loss_out, 0, scale * (wp.dot(e, e) + rot_weight * rot))


@dataclass
class ContactParams:
    """The parameters one may fit, each a 1-element float32 Warp array (``requires_grad`` to get ``.grad``).

    mu: Coulomb friction coefficient; k_p: contact stiffness per sample point [N/m] (eq. 3.3);
    d_lin: linear velocity damping [N s/m] (eq. 3.7).
    """

    mu: wp.array
    k_p: wp.array
    d_lin: wp.array

    @staticmethod
    def from_sim_params(params: SimParams, device: str, requires_grad: bool = True) -> "ContactParams":
        """Arrays holding ``params.mu``, ``params.k_p`` and ``params.d_lin`` on ``device``."""
        return ContactParams(**{
            name: wp.array([float(getattr(params, name))], dtype=wp.float32, device=device, requires_grad=requires_grad)
            for name in FIT_PARAMETERS
        })  # fmt: skip

    def values(self) -> dict[str, float]:
        return {name: float(getattr(self, name).numpy()[0]) for name in FIT_PARAMETERS}

    def grads(self) -> dict[str, float]:
        """d(loss)/d(parameter) after ``tape.backward`` (0 for an array without gradient)."""
        return {name: float(a.grad.numpy()[0]) if a.grad is not None else 0.0
                for name in FIT_PARAMETERS for a in [getattr(self, name)]}


@dataclass
class DiffTrajectory:
    """A recorded differentiable rollout of B worlds over T frames (Warp arrays on the rollout's device).

    x: (T+1, B, 7) float32 poses ``[x, y, z, qw, qx, qy, qz]`` of A in O, frame 0 = start;
    x_dot: (T+1, B, 6) twists ``[v, omega]`` in O; f_h: (T, B) ``wp.spatial_vector`` command wrenches
    ``[f, tau]`` in A_o (``wp.to_torch(f_h.grad)`` is (T, B, 6)); contact: the parameters used;
    contacts: (T, B) int32 penetrating samples summed over each frame's substeps (as ``AssemblySim``).
    """

    x: wp.array
    x_dot: wp.array
    f_h: wp.array
    contact: ContactParams
    contacts: wp.array


class DiffSim:
    """Differentiable simulator of one task (geometry and parameters packed once, rollouts repeated).

    Args:
        task: the assembly task.
        params: overrides ``task.sim_params`` when given (``mu``, ``k_p``, ``d_lin`` are defaults that a
            rollout's ``ContactParams`` replace).
        device: Warp device, e.g. ``"cpu"`` or ``"cuda:0"``.
        cluster_cell: as in ``AssemblySim``; the same value keeps the summation order identical to it.
    """

    def __init__(self, task: AssemblyTask, params: SimParams | None = None, device: str = "cpu",
                 cluster_cell: float | None = None):
        self.task = task
        self.params = params if params is not None else task.sim_params
        self.device = str(wp.get_device(device))
        # the same geometry as AssemblySim, so the samples (and the float sums) come in the same order
        geo = contact_geometry(task, self.device, cluster_cell)
        self._passive_shape, self._active_shape = geo.passive_shape, geo.active_shape
        self._active_samples, self._passive_samples = geo.active_samples, geo.passive_samples
        self._points = self._active_samples.points.shape[0] + self._passive_samples.points.shape[0]
        a, b = self._active_samples, self._passive_samples
        self._clusters = a.clusters + b.clusters
        # cluster index of every point of the (active, passive) sample sequence
        owner = [np.repeat(np.arange(s.clusters), np.diff(s.start.numpy())) + off
                 for s, off in ((a, 0), (b, a.clusters))]
        self._point_cluster = wp.array(np.concatenate(owner).astype(np.int32), dtype=wp.int32, device=self.device)
        self._step_params = step_params(self.params, task.active)

    def rollout(self, start_poses, f_h, contact: ContactParams | None = None,
                requires_grad: bool = True) -> tuple[DiffTrajectory, wp.Tape | None]:
        """Simulate T frames of ``params.substeps`` substeps from ``start_poses`` at rest.

        Args:
            start_poses: (B, 7) ``[x, y, z, qw, qx, qy, qz]`` unit quaternions (torch, numpy).
            f_h: (T, B, 6) wrenches (torch, numpy), or a (T, B) ``wp.spatial_vector`` array on this device
                (used as is, so its ``.grad`` is the caller's).
            contact: the fit-able parameters; default ``ContactParams.from_sim_params(params)``.
            requires_grad: record a ``wp.Tape`` and give every state array a gradient.
        Returns:
            ``(trajectory, tape)``; ``tape`` is None when ``requires_grad`` is False. Call
            ``tape.backward(loss)`` (e.g. ``trajectory_loss``) and read ``contact.mu.grad``, ``f_h.grad``.
        """
        x0 = _as_float_tensor(start_poses, "start_poses", 2, 7)
        B = x0.shape[0]
        check_start_poses(x0, torch.arange(B))
        f = self._wrench_array(f_h, B, requires_grad)
        T = f.shape[0]
        if contact is None:
            contact = ContactParams.from_sim_params(self.params, self.device, requires_grad)
        _check_contact(contact, self.device)
        d, rg = self.device, requires_grad

        body_q = wp.zeros(B, dtype=wp.transform, device=d, requires_grad=rg)
        body_qd = wp.zeros(B, dtype=wp.spatial_vector, device=d, requires_grad=rg)
        wp.launch(import_state_kernel, dim=B, device=d,
                  inputs=[wp.from_torch(x0.to(d)), wp.zeros((B, 6), dtype=wp.float32, device=d),
                          wp.ones(B, dtype=wp.int32, device=d)],
                  outputs=[body_q, body_qd, wp.zeros(B, dtype=wp.int32, device=d)])
        x = wp.zeros((T + 1, B, 7), dtype=wp.float32, device=d, requires_grad=rg)
        x_dot = wp.zeros((T + 1, B, 6), dtype=wp.float32, device=d, requires_grad=rg)
        contacts = wp.zeros((T, B), dtype=wp.int32, device=d)
        near = None
        shapes = [self._passive_shape, self._active_shape, self._active_samples, self._passive_samples]
        blocks = None
        # friction anchors per point, (B, points): the tape needs every substep's own arrays, a plain rollout
        # alternates two
        anchors = [(wp.zeros((B, self._points), dtype=wp.vec3, device=d, requires_grad=rg),
                    wp.zeros((B, self._points), dtype=wp.int32, device=d)) for _ in range(2)]
        tape = wp.Tape() if rg else None
        with tape if rg else contextlib.nullcontext():
            wp.launch(export_state_kernel, dim=B, device=d, inputs=[body_q, body_qd, 0], outputs=[x, x_dot])
            for t in range(T):
                for _ in range(self.params.substeps):
                    if rg or blocks is None:  # the tape's replay reads every substep's system and cull flags
                        blocks = [wp.zeros(B, dtype=dt, device=d, requires_grad=rg)
                                  for dt in (wp.mat33, wp.mat33, wp.mat33, wp.vec3, wp.vec3)]
                        near = wp.zeros((B, self._clusters), dtype=wp.int32, device=d)
                        u_free = wp.zeros(B, dtype=wp.spatial_vector, device=d, requires_grad=rg)
                    if rg:
                        anchors = [anchors[1], (wp.zeros((B, self._points), dtype=wp.vec3, device=d, requires_grad=True),
                                                wp.zeros((B, self._points), dtype=wp.int32, device=d))]
                    else:
                        anchors = [anchors[1], anchors[0]]
                        anchors[1][0].zero_()
                        anchors[1][1].zero_()
                    wp.launch(base_system_kernel, dim=B, device=d,
                              inputs=[self._step_params, contact.d_lin, f, t, body_q, body_qd],
                              outputs=[*blocks, u_free])
                    # integer flags carry no gradient: keep the cull off the tape
                    wp.launch(cluster_cull_kernel, dim=(B, self._clusters), device=d, inputs=[*shapes, body_q],
                              outputs=[near], record_tape=False)
                    wp.launch(contact_kernel, dim=(B, self._points), device=d,
                              inputs=[*shapes, self._step_params, contact.mu, contact.k_p, self._point_cluster, t,
                                      body_q, body_qd, near, u_free, *anchors[0]],
                              outputs=[*blocks, contacts, *anchors[1]])
                    q_next = wp.zeros(B, dtype=wp.transform, device=d, requires_grad=rg)
                    qd_next = wp.zeros(B, dtype=wp.spatial_vector, device=d, requires_grad=rg)
                    wp.launch(solve_integrate_kernel, dim=B, device=d,
                              inputs=[self._step_params, *blocks, body_q], outputs=[q_next, qd_next])
                    body_q, body_qd = q_next, qd_next
                wp.launch(export_state_kernel, dim=B, device=d, inputs=[body_q, body_qd, t + 1], outputs=[x, x_dot])
        return DiffTrajectory(x=x, x_dot=x_dot, f_h=f, contact=contact, contacts=contacts), tape

    def _wrench_array(self, f_h, B: int, requires_grad: bool) -> wp.array:
        if isinstance(f_h, wp.array):
            if f_h.dtype != wp.spatial_vector or f_h.ndim != 2 or f_h.shape[1] != B:
                raise ValueError(f"a Warp f_h must be a (T, {B}) array of wp.spatial_vector, got shape {f_h.shape} "
                                 f"of {f_h.dtype}")
            if str(f_h.device) != self.device:
                raise ValueError(f"f_h lives on {f_h.device}, the simulator on {self.device}")
            f = f_h
            if not np.isfinite(f.numpy()).all():
                raise ValueError("f_h holds NaN or inf")
            return f
        t = _as_float_tensor(f_h, "f_h", 3, 6)
        if t.shape[1] != B:
            raise ValueError(f"f_h must have shape (T, {B}, 6) for {B} start poses, got {tuple(t.shape)}")
        if t.shape[0] < 1:
            raise ValueError("f_h must hold at least one frame")
        if not torch.isfinite(t).all():
            raise ValueError("f_h holds NaN or inf")
        return wp.array(t.cpu().numpy(), dtype=wp.spatial_vector, device=self.device, requires_grad=requires_grad)


def rollout_differentiable(task: AssemblyTask, params: SimParams | None, start_poses, f_h, device: str = "cpu",
                           requires_grad: bool = True,
                           contact: ContactParams | None = None) -> tuple[DiffTrajectory, wp.Tape | None]:
    """One-shot ``DiffSim(task, params, device).rollout(start_poses, f_h, contact, requires_grad)``.

    start_poses (B, 7), f_h (T, B, 6); returns the (T+1, B, 7) trajectory (``.x``) and its tape.
    """
    return DiffSim(task, params, device).rollout(start_poses, f_h, contact, requires_grad)


def trajectory_loss(x: wp.array, x_ref, tape: wp.Tape | None = None, rot_weight: float = 0.0) -> wp.array:
    """Mean squared pose error of frames 1..T: ``mean_t,b ||p - p_ref||^2 + rot_weight min||q -+ q_ref||^2``.

    x: (T+1, B, 7) Warp array (a ``DiffTrajectory.x``); x_ref: the same shape (torch, numpy or Warp);
    rot_weight [m^2]: weight of the sign-invariant orientation error. Returns a 1-element array [m^2];
    when ``tape`` is given the loss is recorded on it, ready for ``tape.backward(loss)``.
    """
    if x.ndim != 3 or x.shape[2] != 7:
        raise ValueError(f"x must be a (T+1, B, 7) array, got shape {x.shape}")
    ref = x_ref if isinstance(x_ref, wp.array) else wp.array(
        _as_float_tensor(x_ref, "x_ref", 3, 7).cpu().numpy(), dtype=wp.float32, device=x.device)
    if tuple(ref.shape) != tuple(x.shape):
        raise ValueError(f"x_ref must have the shape of x {tuple(x.shape)}, got {tuple(ref.shape)}")
    T, B = x.shape[0] - 1, x.shape[1]
    if T < 1:
        raise ValueError("the trajectory must hold at least one frame after the start")
    loss = wp.zeros(1, dtype=wp.float32, device=x.device, requires_grad=x.requires_grad)
    with tape if tape is not None else contextlib.nullcontext():
        wp.launch(trajectory_loss_kernel, dim=(T, B), device=x.device,
                  inputs=[x, ref, float(rot_weight), 1.0 / (T * B)], outputs=[loss])
    return loss


def _as_float_tensor(a, name: str, ndim: int, cols: int) -> torch.Tensor:
    t = torch.as_tensor(a)
    if t.ndim != ndim or t.shape[-1] != cols:
        want = f"(B, {cols})" if ndim == 2 else f"(T, B, {cols})"
        raise ValueError(f"{name} must have shape {want}, got {tuple(t.shape)}")
    if not t.is_floating_point():
        raise TypeError(f"{name} must be a floating-point array, got {t.dtype}")
    return t.to(torch.float32).contiguous()


def _check_contact(contact: ContactParams, device: str) -> None:
    for name in FIT_PARAMETERS:
        a = getattr(contact, name)
        if not isinstance(a, wp.array) or a.shape != (1,) or a.dtype != wp.float32:
            raise ValueError(f"ContactParams.{name} must be a 1-element float32 wp.array, got {a!r}")
        if str(a.device) != device:
            raise ValueError(f"ContactParams.{name} lives on {a.device}, the simulator on {device}")
        v = float(a.numpy()[0])
        if not np.isfinite(v) or v < 0.0 or (v == 0.0 and name != "mu"):
            raise ValueError(f"ContactParams.{name} must be finite and {'>= 0' if name == 'mu' else '> 0'}, got {v}")
