"""The fused frame kernel: one thread per world advances one 100 Hz frame (all substeps).

Per substep: the optional coupling to a moving target (an arm's flange, ``coupling.py``), broad phase by sample clusters (a cluster whose centre is farther from the other part
than its radius is skipped), narrow phase per sample point, assembly of the 6x6 linearly implicit
system (damping eq. 3.7 + contact springs/dampers + friction, ``contact.py``), a 3x3-block solve and
the pose update. State stays in registers across substeps; one launch per frame. The model structs and
the state import/export live in ``model.py`` (shared with ``differentiable.py``), the codes in ``status.py``.
"""

from __future__ import annotations

import functools
import re

import warp as wp

from warp_assembly.geometry.sdf import (
    SDF_FAR,
    SdfShape,
    sdf_eval,
    sdf_eval_owner_masked,
    sdf_owner_normal,
    sdf_relevant_mask,
)
from warp_assembly.sim.contact import (
    ImplicitSystem,
    add_point_contact,
    base_system,
    integrate_pose,
    point_contact,
    point_velocity,
    solve_blocks,
)
from warp_assembly.sim.convention import transform_from_row, twist_from_row
from warp_assembly.sim.coupling import CouplingParams, add_coupling, coupling_wrench, rotation_error
from warp_assembly.sim.model import Samples, StepParams
from warp_assembly.sim.status import Status


def cpu_flags_with_inlining(base: str | None) -> str:
    """Warp's CPU compiler flags ``base`` (``None``: host features only) with LLVM's inlining thresholds raised.

    The frame kernel is one deep call tree (SDF primitives inside CSG loops inside the sample loops) that the
    default thresholds (9000 / 3000) leave partly out of line: 50000 / 20000 measured about 10 % faster on the
    peg-in-hole benchmark, with trajectories bit for bit the same (``docs/simulator.md``)."""
    # both spellings of an LLVM option: "-mllvm=-opt=N" and "-mllvm -opt=N"
    kept = re.sub(r"-mllvm[= ]-inline-(cold-callsite-)?threshold=\d+", "", base if base is not None else "-march=native")
    return " ".join(kept.split() + ["-mllvm=-inline-threshold=50000", "-mllvm=-inline-cold-callsite-threshold=20000"])


# the fused kernel is never differentiated (see differentiable.py); skipping adjoints keeps it lean
wp.set_module_options({"enable_backward": False,
                       "cpu_compiler_flags": cpu_flags_with_inlining(getattr(wp.config, "cpu_compiler_flags", None))})

# a sample's depth grows at most by the motion of the part (SDFs are 1-Lipschitz): a deeper new contact was
# missed before, a defect that flags the world; the factor and the slack cover float rounding and grids
DEPTH_JUMP_FACTOR = wp.constant(2.0)
DEPTH_JUMP_SLACK = wp.constant(2.0e-5)
# a sample is skipped while its clearance bound exceeds this much (m, times 1 + the scene's length scale in m):
# far above the float32 rounding of the sample positions and distances it must cover (~1e-7 relative)
CLEARANCE_SLACK = wp.constant(2.0e-5)
# the bounds' reference pose follows the part once it moved this fraction of `cache_pad` from it
BOUND_SHIFT = wp.constant(0.125)


@wp.func
def finite6(v: wp.spatial_vector) -> bool:
    """No NaN or inf among the six entries."""
    ok = True
    for i in range(6):
        if not wp.isfinite(v[i]):
            ok = False
    return ok


@wp.func
def add_anchored_contact(
    sys: ImplicitSystem,
    prm: StepParams,
    d: float,
    n: wp.vec3,
    r: wp.vec3,
    u_prev: wp.spatial_vector,
    k: int,
    stamp: int,
    tid: int,
    anchor_s: wp.array2d(dtype=wp.vec3),
    anchor_stamp: wp.array2d(dtype=wp.int32),
) -> ImplicitSystem:
    """``sys`` plus the penetrating sample ``k`` of world ``tid`` (depth ``d``, normal ``n``, offset ``r``),
    reading its friction anchor of the previous substep and storing the new one when it sticks."""
    anchored = int(0)
    s_prev = wp.vec3(0.0)
    if anchor_stamp[tid, k] == stamp - 1:
        anchored = 1
        s_prev = anchor_s[tid, k]
    pc = point_contact(d, n, point_velocity(u_prev, r), point_velocity(sys.u_free, r), s_prev, anchored, prm.h,
                       prm.k_p, prm.k_d, prm.ramp_depth, prm.mu, prm.k_t, prm.c_stick, prm.slip_velocity,
                       prm.stick_velocity)
    if pc.stick != 0:
        anchor_s[tid, k] = pc.s
        anchor_stamp[tid, k] = stamp
    return add_point_contact(sys, pc, n, r)


@functools.cache
def frame_world_func(clearance_bounds: bool):
    """``frame_world`` without (``False``) or with clearance bounds (``True``; its docstring), two Warp functions
    of one source: the bounds' code is compiled into the second only, since even unused it slowed the frame by
    ~25 %. Per frame, one thread, results bit for bit the same: the peg of ``scripts/bench_sim.py``, whose samples
    all stay within its 57 um clearance while it slides, 0.7x (6.6 -> 9.2 us); the toy brick pushed into its slot
    2.3x (18.8 -> 8 us); :class:`~warp_assembly.sim.AssemblySim` picks one (``clearance_bounds``)."""

    def frame_world(
        # Model:
        passive: SdfShape,
        active: SdfShape,
        active_samples: Samples,
        passive_samples: Samples,
        prm: StepParams,
        coupling: CouplingParams,
        # Data in:
        f_h_in: wp.array(dtype=wp.spatial_vector),
        target_q_in: wp.array(dtype=wp.transform),
        target_qd_in: wp.array(dtype=wp.spatial_vector),
        # Data out (the state, status, previous depth and cluster cache are read too: updated in place):
        body_q_out: wp.array(dtype=wp.transform),
        body_qd_out: wp.array(dtype=wp.spatial_vector),
        status_out: wp.array(dtype=wp.int32),
        contact_wrench_out: wp.array(dtype=wp.spatial_vector),
        max_depth_out: wp.array(dtype=wp.float32),
        contact_count_out: wp.array(dtype=wp.int32),
        cache_pose_out: wp.array(dtype=wp.transform),
        cache_valid_out: wp.array(dtype=wp.int32),
        active_masks_out: wp.array2d(dtype=wp.int32),
        passive_masks_out: wp.array2d(dtype=wp.int32),
        coupling_wrench_out: wp.array(dtype=wp.spatial_vector),
        anchor_s_out: wp.array2d(dtype=wp.vec3),
        anchor_stamp_out: wp.array2d(dtype=wp.int32),
        clock_out: wp.array(dtype=wp.int32),
        clearance_out: wp.array2d(dtype=wp.float32),
        cluster_clearance_out: wp.array2d(dtype=wp.float32),
        bound_pose_out: wp.array(dtype=wp.transform),
        odometer_out: wp.array2d(dtype=wp.float64),
        tid: int,
    ):
        """One frame of world ``tid`` (arrays are (B,), masks (B, clusters), anchors (B, samples): active samples,
        then passive ones); a world whose status is not ``OK`` is skipped, a world that fails a check gets its code
        and keeps its previous state. :data:`frame_kernel` runs it for every world; an arm loop that steps the
        held part between its own stages (``skill_controller.arm_loop``) calls it per control cycle.

        Friction anchors (``contact.point_contact``): a sticking sample stores its spring's stretch and the
        substep's stamp (``clock + substep``); it is anchored in the next substep only if that stamp is the
        previous substep's, so a sample that left contact, or a world that was reset (its clock jumps), starts
        fresh without any array being cleared.

        Clearance bounds (the ``clearance_bounds`` variant only; ``clearance_out`` per sample,
        ``cluster_clearance_out`` per cluster, active then passive):
        an evaluated sample stores its signed distance ``phi`` less ``m``, how far it may have moved from where it
        is at the reference pose ``bound_pose_out`` (``|dp| + angle * lever``, the lever bounding its cluster's
        points' distance from A's origin), plus how far the reference itself has moved since the cluster masks'
        refresh (``odometer_out``: summed translations and rotations, the rotations times that lever). SDFs of
        boxes and cylinders, and their unions and cuts, are 1-Lipschitz, so by the triangle inequality its distance
        now is at least ``stored - odometer - m_now``: while that exceeds a slack it cannot penetrate and is skipped,
        its stored bound staying valid; a cluster whose smallest bound allows it is skipped whole. The reference
        follows the part in steps of ``BOUND_SHIFT * cache_pad``, so a part that dwells (jitter) keeps tight
        bounds and one that slides adds only its path. Only samples that cannot touch are skipped, so the
        contacts, their order and every result are those of evaluating all (the refresh evaluates every sample and
        restarts the bounds). Parts with grid or mesh primitives, whose distances are not exactly 1-Lipschitz,
        evaluate every sample."""
        if status_out[tid] != wp.static(Status.OK.value):
            return
        fh = f_h_in[tid]
        if not finite6(fh):
            status_out[tid] = wp.static(Status.NONFINITE_INPUT.value)
            return
        f_ext = wp.spatial_top(fh)
        t_ext = wp.spatial_bottom(fh)

        X = body_q_out[tid]
        p = wp.transform_get_translation(X)
        q = wp.transform_get_rotation(X)
        qd = body_qd_out[tid]
        v = wp.spatial_top(qd)
        w = wp.spatial_bottom(qd)
        h = prm.h

        wrench_f = wp.vec3(0.0)
        wrench_t = wp.vec3(0.0)
        coupled_f = wp.vec3(0.0)
        coupled_t = wp.vec3(0.0)
        # the target is given at the end of the frame; substep s sees it (substeps - 1 - s) h earlier
        Xt = target_q_in[tid]
        ut = target_qd_in[tid]
        v_t = wp.spatial_top(ut)
        w_t = wp.spatial_bottom(ut)
        deepest = float(0.0)
        touching = int(0)
        # the previous frame's deepest sample: no sample can be deeper than that plus the motion since;
        # negative right after a reset, when a start pose's own penetration is the baseline, not a defect
        prev_deepest = max_depth_out[tid]
        jumped = int(0)

        # Cluster masks are cached across substeps and frames: computed at a pose for balls padded by
        # `cache_pad`, they stay conservative until the part has moved (|dp| + angle * reach) more than that.
        valid = cache_valid_out[tid]
        Xc = cache_pose_out[tid]

        clock = clock_out[tid]
        na = active_samples.points.shape[0]
        nca = active_samples.clusters
        if wp.static(clearance_bounds):
            Xb = bound_pose_out[tid]
            odo_p = odometer_out[tid, 0]
            odo_th = odometer_out[tid, 1]

        for _s in range(prm.substeps):
            stamp = clock + _s
            allowed = prev_deepest + DEPTH_JUMP_SLACK + DEPTH_JUMP_FACTOR * h * (wp.length(v) + wp.length(w) * prm.reach)
            if prev_deepest < 0.0:
                allowed = SDF_FAR
            sub_deepest = float(0.0)
            R = wp.quat_to_matrix(q)
            I_world = R * wp.diag(prm.inertia) * wp.transpose(R)
            sys = base_system(prm.mass, I_world, prm.d_lin, prm.d_rot, h, v, w, f_ext, t_ext)
            p_t = wp.vec3(0.0)
            q_t = wp.quat_identity()
            if coupling.enabled != 0:
                back = float(prm.substeps - 1 - _s) * h
                Xs = integrate_pose(wp.transform_get_translation(Xt), wp.transform_get_rotation(Xt), -v_t, -w_t, back)
                p_t = wp.transform_get_translation(Xs)
                q_t = wp.transform_get_rotation(Xs)
                sys = add_coupling(sys, coupling, h, p, q, p_t, q_t, v_t, w_t)
            # the contact-free step's twist: the normal-force floor's predictor (contact.py)
            sys.u_free = solve_blocks(sys.P, sys.Q, sys.R, sys.b1, sys.b2)
            u_prev = wp.spatial_vector(v, w)

            # whole-body broad phase: the active part's bounding sphere against the passive solid
            centre = p + R * prm.bound_center
            near = sdf_eval(passive, centre) < prm.bound_radius + prm.cache_pad
            if valid != 0:
                dq = q * wp.quat_inverse(wp.transform_get_rotation(Xc))
                angle = 2.0 * wp.acos(wp.min(wp.abs(dq[3]), 1.0))
                if wp.length(p - wp.transform_get_translation(Xc)) + angle * prm.reach > prm.cache_pad:
                    valid = 0
            if not near:
                valid = 0  # nothing cached while far away: the next near substep refreshes
            refresh = valid == 0
            if near:
                if refresh:
                    Xc = wp.transform(p, q)
                    valid = 1
                if wp.static(clearance_bounds):
                    # the bounds of each part whose SDF is 1-Lipschitz: kept (each evaluation stores one), and
                    # checked except in a refresh, which restarts them at the current pose
                    keep_passive = prm.lipschitz_passive != 0
                    keep_active = prm.lipschitz_active != 0
                    check_passive = keep_passive and not refresh
                    check_active = keep_active and not refresh
                    if refresh:
                        Xb = wp.transform(p, q)
                        odo_p = wp.float64(0.0)
                        odo_th = wp.float64(0.0)
                    p_c = wp.transform_get_translation(Xc)
                    dp_b = float(0.0)
                    th_b = float(0.0)
                    slack = float(0.0)
                    if check_passive or check_active:
                        # the part's motion from the reference; the angle by atan2, exact at the small angles that
                        # matter here (acos loses those below ~1e-3 rad)
                        dp_b = wp.length(p - wp.transform_get_translation(Xb))
                        dq_b = q * wp.quat_inverse(wp.transform_get_rotation(Xb))
                        th_b = 2.0 * wp.atan2(wp.length(wp.vec3(dq_b[0], dq_b[1], dq_b[2])), wp.abs(dq_b[3]))
                        if dp_b + th_b * prm.reach > BOUND_SHIFT * prm.cache_pad:
                            # the reference moves to the part; the odometers take the step, rounded up
                            odo_p = odo_p + wp.float64(dp_b * (1.0 + 1.0e-6) + 1.0e-9)
                            odo_th = odo_th + wp.float64(th_b + 1.0e-6)
                            Xb = wp.transform(p, q)
                            dp_b = 0.0
                            th_b = 0.0
                        slack = CLEARANCE_SLACK * (1.0 + wp.length(p) + prm.reach)
                # active samples against the passive solid (normal: out of the passive part)
                for c in range(active_samples.clusters):
                    mask = int(0)
                    if refresh:
                        cc = p + R * active_samples.center[c]
                        mask = sdf_relevant_mask(passive, cc, active_samples.radius[c] + prm.cache_pad, prm.max_penetration)
                        active_masks_out[tid, c] = mask
                    else:
                        mask = active_masks_out[tid, c]
                    if wp.static(clearance_bounds):
                        # the cluster's points are at most m from where they are at the reference pose, which
                        # moved at most `shift` since the refresh
                        m = float(0.0)
                        shift = wp.float64(0.0)
                        if mask != 0 and keep_passive:
                            lever = wp.length(active_samples.center[c]) + active_samples.radius[c]
                            m = dp_b + th_b * lever
                            shift = odo_p + odo_th * wp.float64(lever)
                            if check_passive:
                                if wp.float64(cluster_clearance_out[tid, c]) - shift - wp.float64(m) > wp.float64(slack):
                                    mask = 0
                    if mask != 0:
                        if wp.static(clearance_bounds):
                            lowest = float(SDF_FAR)
                        for i in range(active_samples.start[c], active_samples.start[c + 1]):
                            if wp.static(clearance_bounds):
                                # a skip by `continue`: a branch around the contact below would make Warp select the
                                # whole implicit system once more per sample
                                if check_passive:
                                    if wp.float64(clearance_out[tid, i]) - shift - wp.float64(m) > wp.float64(slack):
                                        lowest = wp.min(lowest, clearance_out[tid, i])
                                        continue
                            r = R * active_samples.points[i]
                            x = p + r
                            phi, owner = sdf_eval_owner_masked(passive, x, mask)
                            if phi < 0.0:
                                d = -phi
                                n = sdf_owner_normal(passive, owner, x, prm.normal_eps)
                                sys = add_anchored_contact(sys, prm, d, n, r, u_prev, i, stamp, tid, anchor_s_out,
                                                           anchor_stamp_out)
                                sub_deepest = wp.max(sub_deepest, d)
                                touching += 1
                            if wp.static(clearance_bounds):
                                if keep_passive:
                                    bound = wp.float32(wp.float64(phi) - wp.float64(m) + shift)
                                    clearance_out[tid, i] = bound
                                    lowest = wp.min(lowest, bound)
                        if wp.static(clearance_bounds):
                            if keep_passive:
                                cluster_clearance_out[tid, c] = lowest
                # passive edge samples against the active solid (normal: into the active part's outside, negated)
                Rt = wp.transpose(R)
                for c in range(passive_samples.clusters):
                    mask = int(0)
                    if refresh:
                        # cheap sphere-sphere test first: most of the passive part's edges are far from the active part
                        rc = passive_samples.radius[c] + prm.cache_pad
                        if wp.length(passive_samples.center[c] - centre) <= prm.bound_radius + rc:
                            ca = Rt * (passive_samples.center[c] - p)
                            mask = sdf_relevant_mask(active, ca, rc, prm.max_penetration)
                        passive_masks_out[tid, c] = mask
                    else:
                        mask = passive_masks_out[tid, c]
                    if wp.static(clearance_bounds):
                        m = float(0.0)
                        shift = wp.float64(0.0)
                        if mask != 0 and keep_active:
                            # in A's frame a passive point moves by at most |dp| + angle |e - p|, and |e - p| is at most
                            # its cluster's lever from the cache pose plus cache_pad, the farthest the part goes from
                            # that pose before a refresh
                            lever = wp.length(passive_samples.center[c] - p_c) + passive_samples.radius[c] + prm.cache_pad
                            m = dp_b + th_b * lever
                            shift = odo_p + odo_th * wp.float64(lever)
                            if check_active:
                                if wp.float64(cluster_clearance_out[tid, nca + c]) - shift - wp.float64(m) > wp.float64(slack):
                                    mask = 0
                    if mask != 0:
                        if wp.static(clearance_bounds):
                            lowest = float(SDF_FAR)
                        for i in range(passive_samples.start[c], passive_samples.start[c + 1]):
                            if wp.static(clearance_bounds):
                                if check_active:
                                    if wp.float64(clearance_out[tid, na + i]) - shift - wp.float64(m) > wp.float64(slack):
                                        lowest = wp.min(lowest, clearance_out[tid, na + i])
                                        continue
                            e = passive_samples.points[i]
                            ea = Rt * (e - p)
                            phi, owner = sdf_eval_owner_masked(active, ea, mask)
                            if phi < 0.0:
                                d = -phi
                                n = -(R * sdf_owner_normal(active, owner, ea, prm.normal_eps))
                                sys = add_anchored_contact(sys, prm, d, n, e - p, u_prev, na + i, stamp, tid,
                                                           anchor_s_out, anchor_stamp_out)
                                sub_deepest = wp.max(sub_deepest, d)
                                touching += 1
                            if wp.static(clearance_bounds):
                                if keep_active:
                                    bound = wp.float32(wp.float64(phi) - wp.float64(m) + shift)
                                    clearance_out[tid, na + i] = bound
                                    lowest = wp.min(lowest, bound)
                        if wp.static(clearance_bounds):
                            if keep_active:
                                cluster_clearance_out[tid, nca + c] = lowest
            if sub_deepest > allowed:
                jumped = 1
            deepest = wp.max(deepest, sub_deepest)
            prev_deepest = sub_deepest

            u = solve_blocks(sys.P, sys.Q, sys.R, sys.b1, sys.b2)
            v_new = wp.spatial_top(u)
            w_new = wp.spatial_bottom(u)
            Xn = integrate_pose(p, q, v_new, w_new, h)
            # contact wrench consistent with the implicit step: M (u' - u)/h + D u' - f_h - coupling
            fc = wp.spatial_vector()
            if coupling.enabled != 0:
                fc = coupling_wrench(coupling, wp.transform_get_translation(Xn), wp.transform_get_rotation(Xn), v_new,
                                     w_new, p_t, q_t, v_t, w_t)
                coupled_f += wp.spatial_top(fc)
                coupled_t += wp.spatial_bottom(fc)
            wrench_f += (v_new - v) * (prm.mass / h) + v_new * prm.d_lin - f_ext - wp.spatial_top(fc)
            wrench_t += I_world * (w_new - w) / h + w_new * prm.d_rot - t_ext - wp.spatial_bottom(fc)
            p = wp.transform_get_translation(Xn)
            q = wp.transform_get_rotation(Xn)
            v = v_new
            w = w_new

        scale = 1.0 / float(prm.substeps)
        state_ok = wp.isfinite(p[0]) and wp.isfinite(p[1]) and wp.isfinite(p[2]) and wp.isfinite(q[3])
        state_ok = state_ok and finite6(wp.spatial_vector(v, w))
        if not state_ok:
            status_out[tid] = wp.static(Status.NONFINITE_STATE.value)
            return
        if deepest > prm.max_penetration:
            status_out[tid] = wp.static(Status.PENETRATION.value)
            return
        if jumped != 0:
            max_depth_out[tid] = deepest  # kept for the report: how deep the missed contact was found
            status_out[tid] = wp.static(Status.DEPTH_JUMP.value)
            return
        # an over-stretched coupling is the cause when it also throws the part too fast
        if coupling.enabled != 0:
            stretch = wp.length(wp.transform_get_translation(Xt) - p)
            if stretch > coupling.max_stretch or wp.length(rotation_error(wp.transform_get_rotation(Xt), q)) > coupling.max_angle:
                status_out[tid] = wp.static(Status.COUPLING.value)
                return
        if wp.length(v) > prm.max_speed:
            status_out[tid] = wp.static(Status.SPEED.value)
            return
        body_q_out[tid] = wp.transform(p, q)
        body_qd_out[tid] = wp.spatial_vector(v, w)
        cache_pose_out[tid] = Xc
        cache_valid_out[tid] = valid
        contact_wrench_out[tid] = wp.spatial_vector(wrench_f * scale, wrench_t * scale)
        max_depth_out[tid] = deepest
        contact_count_out[tid] = touching
        coupling_wrench_out[tid] = wp.spatial_vector(coupled_f * scale, coupled_t * scale)
        clock_out[tid] = clock + prm.substeps
        if wp.static(clearance_bounds):
            bound_pose_out[tid] = Xb
            odometer_out[tid, 0] = odo_p
            odometer_out[tid, 1] = odo_th

    return wp.func(frame_world, name=f"frame_world_b{int(clearance_bounds)}", module=__name__)


frame_world = frame_world_func(False)


def _frame_kernel(clearance_bounds: bool) -> wp.Kernel:
    frame = frame_world_func(clearance_bounds)

    def frame_kernel(
        # Model:
        passive: SdfShape,
        active: SdfShape,
        active_samples: Samples,
        passive_samples: Samples,
        prm: StepParams,
        coupling: CouplingParams,
        # Data in:
        f_h_in: wp.array(dtype=wp.spatial_vector),
        target_q_in: wp.array(dtype=wp.transform),
        target_qd_in: wp.array(dtype=wp.spatial_vector),
        # In:
        world_offset: wp.int32,
        # Data out: see frame_world
        body_q_out: wp.array(dtype=wp.transform),
        body_qd_out: wp.array(dtype=wp.spatial_vector),
        status_out: wp.array(dtype=wp.int32),
        contact_wrench_out: wp.array(dtype=wp.spatial_vector),
        max_depth_out: wp.array(dtype=wp.float32),
        contact_count_out: wp.array(dtype=wp.int32),
        cache_pose_out: wp.array(dtype=wp.transform),
        cache_valid_out: wp.array(dtype=wp.int32),
        active_masks_out: wp.array2d(dtype=wp.int32),
        passive_masks_out: wp.array2d(dtype=wp.int32),
        coupling_wrench_out: wp.array(dtype=wp.spatial_vector),
        anchor_s_out: wp.array2d(dtype=wp.vec3),
        anchor_stamp_out: wp.array2d(dtype=wp.int32),
        clock_out: wp.array(dtype=wp.int32),
        clearance_out: wp.array2d(dtype=wp.float32),
        cluster_clearance_out: wp.array2d(dtype=wp.float32),
        bound_pose_out: wp.array(dtype=wp.transform),
        odometer_out: wp.array2d(dtype=wp.float64),
    ):
        frame(passive, active, active_samples, passive_samples, prm, coupling, f_h_in, target_q_in, target_qd_in,
              body_q_out, body_qd_out, status_out, contact_wrench_out, max_depth_out, contact_count_out, cache_pose_out,
              cache_valid_out, active_masks_out, passive_masks_out, coupling_wrench_out, anchor_s_out,
              anchor_stamp_out, clock_out, clearance_out, cluster_clearance_out, bound_pose_out, odometer_out,
              wp.tid() + world_offset)

    return wp.Kernel(frame_kernel, key=f"frame_kernel_b{int(clearance_bounds)}", module=wp.get_module(__name__))


# one frame (frame_world) of world ``world_offset + tid``: a launch may cover one contiguous chunk; without and
# with the clearance bounds
frame_kernel = _frame_kernel(False)
frame_kernel_bounded = _frame_kernel(True)


@wp.func
def import_target(
    x_in: wp.array2d(dtype=wp.float32),
    x_dot_in: wp.array2d(dtype=wp.float32),
    target_q_out: wp.array(dtype=wp.transform),
    target_qd_out: wp.array(dtype=wp.spatial_vector),
    status_out: wp.array(dtype=wp.int32),
    tid: int,
):
    """World ``tid``'s coupling target in thesis order -> Warp; a non-finite or non-unit target flags it."""
    ok = True
    for i in range(7):
        if not wp.isfinite(x_in[tid, i]):
            ok = False
    for i in range(6):
        if not wp.isfinite(x_dot_in[tid, i]):
            ok = False
    qn = x_in[tid, 3] * x_in[tid, 3] + x_in[tid, 4] * x_in[tid, 4] + x_in[tid, 5] * x_in[tid, 5] + x_in[tid, 6] * x_in[tid, 6]
    if not ok or wp.abs(qn - 1.0) > 1.0e-3:
        if status_out[tid] == wp.static(Status.OK.value):
            status_out[tid] = wp.static(Status.NONFINITE_INPUT.value)
        return
    target_q_out[tid] = transform_from_row(x_in, tid)
    target_qd_out[tid] = twist_from_row(x_dot_in, tid)


@wp.kernel
def import_target_kernel(
    # Data in:
    x_in: wp.array2d(dtype=wp.float32),
    x_dot_in: wp.array2d(dtype=wp.float32),
    # Data out (status read too: only a running world is flagged):
    target_q_out: wp.array(dtype=wp.transform),
    target_qd_out: wp.array(dtype=wp.spatial_vector),
    status_out: wp.array(dtype=wp.int32),
):
    """Coupling targets in thesis order -> Warp (:func:`import_target` for every world)."""
    import_target(x_in, x_dot_in, target_q_out, target_qd_out, status_out, wp.tid())
