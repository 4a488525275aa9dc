"""Newton 1.8 reference for the simulator benchmark (issue 2, section 6): a batched square peg-in-hole.

The same task as ``warp_assembly``'s ``peg_in_hole`` (8 mm square peg, 0.1 mm clearance, 100 Hz frames,
constant downward push, strong velocity damping, eq. 3.7), built with Newton's ``ModelBuilder`` and stepped
by one of Newton's CPU solvers, so ``scripts/bench_sim.py`` can quote its own figure as a ratio against it.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
import warp as wp

SOLVERS = ("xpbd", "semi_implicit", "featherstone", "mujoco")
# Fastest Newton configuration measured stable with every world in contact (see newton_peg_in_hole).
REFERENCE = {"solver": "semi_implicit", "mass_scale": 1000.0, "lateral_force": 1.0}

PEG_HALF = (0.004, 0.004, 0.015)  # 8 x 8 x 30 mm peg [m]
HOLE_WIDTH = 0.008 + 1.0e-4  # 0.1 mm total clearance [m]
HOLE_DEPTH = 0.02  # [m]
WALL = 0.01  # wall thickness around the hole [m]
PLATE = 0.005  # bottom plate thickness [m]
PEG_MASS = 0.1  # real mass [kg]
D_LIN = 2000.0  # linear damping [N s/m]
PUSH = 20.0  # downward push [N]
START_INSIDE = 0.001  # the peg's bottom starts this far below the hole entry [m]
FRAME_DT = 0.01  # 100 Hz [s]
MU = 0.8
K_P = 2.0e5  # contact stiffness for the penalty solvers [N/m]
K_D = 50.0  # contact damping for the penalty solvers [N s/m]


@wp.kernel
def _push_and_damp(body_qd: wp.array(dtype=wp.spatial_vector), push: wp.vec3, d_lin: float, d_rot: float,
                   body_f: wp.array(dtype=wp.spatial_vector)):
    # Velocity damping as an explicit applied force: none of Newton's rigid solvers has a linear one.
    tid = wp.tid()
    qd = body_qd[tid]
    v = wp.spatial_top(qd)
    w = wp.spatial_bottom(qd)
    body_f[tid] = wp.spatial_vector(push - d_lin * v, -d_rot * w)


def _build_model(num_worlds: int, mass_scale: float, solver: str, device: str):
    import newton

    builder = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
    world = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
    cfg = newton.ModelBuilder.ShapeConfig(mu=MU, ke=K_P, kd=K_D, kf=1.0e4, gap=1.0e-3,
                                          density=PEG_MASS * mass_scale / (8.0 * math.prod(PEG_HALF)))
    static = newton.ModelBuilder.ShapeConfig(mu=MU, ke=K_P, kd=K_D, kf=1.0e4, gap=1.0e-3, density=0.0)
    h = 0.5 * HOLE_WIDTH
    outer = h + WALL
    wall_z = -0.5 * HOLE_DEPTH
    # The hole: its entry at z = 0, its floor (the top of the plate) at z = -HOLE_DEPTH.
    boxes = [
        ((0.0, 0.0, -HOLE_DEPTH - 0.5 * PLATE), (outer, outer, 0.5 * PLATE)),
        ((h + 0.5 * WALL, 0.0, wall_z), (0.5 * WALL, outer, 0.5 * HOLE_DEPTH)),
        ((-h - 0.5 * WALL, 0.0, wall_z), (0.5 * WALL, outer, 0.5 * HOLE_DEPTH)),
        ((0.0, h + 0.5 * WALL, wall_z), (h, 0.5 * WALL, 0.5 * HOLE_DEPTH)),
        ((0.0, -h - 0.5 * WALL, wall_z), (h, 0.5 * WALL, 0.5 * HOLE_DEPTH)),
    ]
    for p, half in boxes:
        world.add_shape_box(-1, xform=wp.transform(wp.vec3(*p), wp.quat_identity()),
                            hx=half[0], hy=half[1], hz=half[2], cfg=static)
    z0 = PEG_HALF[2] - START_INSIDE
    peg = world.add_body(xform=wp.transform(wp.vec3(0.0, 0.0, z0), wp.quat_identity()), label="peg")
    world.add_shape_box(peg, hx=PEG_HALF[0], hy=PEG_HALF[1], hz=PEG_HALF[2], cfg=cfg)
    if solver == "mujoco":
        newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    builder.replicate(world, num_worlds)
    return builder.finalize(device=device), z0


def _make_solver(model, solver: str):
    import newton

    if solver == "xpbd":
        return newton.solvers.SolverXPBD(model, iterations=5)
    if solver == "semi_implicit":
        return newton.solvers.SolverSemiImplicit(model, angular_damping=0.0)
    if solver == "featherstone":
        return newton.solvers.SolverFeatherstone(model)
    try:
        return newton.solvers.SolverMuJoCo(model, use_mujoco_cpu=False)
    except ImportError as e:
        raise RuntimeError(f"solver 'mujoco' needs the mujoco / mujoco_warp packages: {e}") from e


def newton_peg_in_hole(num_worlds: int, frames: int, substeps: int = 2, solver: str = "xpbd",
                       mass_scale: float = 100.0, device: str = "cpu", lateral_force: float = 0.0) -> dict:
    """Time B Newton worlds of a square peg pushed into a square hole; return env-frames/s and stability.

    Each world: a static hole of five boxes (plate + four walls, ``HOLE_WIDTH`` = 8.1 mm wide, 20 mm deep;
    boxes because Newton's mesh SDF needs CUDA) and a free 8 x 8 x 30 mm box peg of mass
    ``0.1 kg * mass_scale`` (uniform density, so the inertia scales with it), zero gravity, its bottom
    starting 1 mm inside the hole entry. Per substep a Warp kernel sets ``body_f = [f_push - d_lin v,
    -d_rot w]`` with ``f_push`` = 20 N down and ``d_lin`` = 2000 N s/m (eq. 3.7; explicit, since Newton has
    no linear body damping), ``d_rot`` chosen so rotation decays at the same rate ``d_lin / m`` as
    translation. Then ``CollisionPipeline.collide`` and one solver step. Frames are 10 ms with
    ``substeps`` substeps; 20 warm-up frames, then ``frames`` frames timed three times (median).

    Measured on the shared 2-core CPU machine (0.1 mm clearance, 2 substeps, 20 timed frames; "in contact"
    = ``lateral_force`` 1 N pressing the peg onto a wall; B = 2 for stability, then B = 256 / 1024):
    - ``xpbd`` (SolverXPBD, 5 iterations): diverges at mass_scale 1, 10, 40 (``d_lin dt / m`` > 2);
      free sliding is stable at 100, but in contact at 100 the peg tilts and is ejected from the hole;
      stable in contact from 300: 9.2k / 12.4k env-frames/s.
    - ``semi_implicit`` (SolverSemiImplicit, penalty contact ``ke`` 2e5, ``kd`` 50, ``kf`` 1e4): in contact
      NaN at mass_scale 100 and 300, stable at 1000: 19.5k / 24.6k env-frames/s (fastest stable).
    - ``featherstone`` (SolverFeatherstone, same penalty contact): NaN at 100 and 300, stable at 1000:
      17.5k / 15.6k env-frames/s.
    - ``mujoco``: not measurable here, neither ``mujoco`` nor ``mujoco_warp`` is installed.
    ``REFERENCE`` holds the fastest configuration that stayed stable in contact. Explicit damping is only
    stable while ``d_lin * dt / m < 2``, i.e. ``m > 5 kg`` at 5 ms substeps, so the real 0.1 kg mass
    diverges on every Newton solver, hence ``mass_scale``.

    Args:
        num_worlds: B, number of worlds (> 0).
        frames: timed 100 Hz frames (> 0).
        substeps: physics substeps per frame (>= 1).
        solver: one of ``SOLVERS``.
        mass_scale: factor on the peg's real 0.1 kg mass and its inertia (> 0).
        device: Warp device, e.g. ``"cpu"`` or ``"cuda:0"``.
        lateral_force: constant +x force [N] added to the push, pressing the peg onto one wall so that
            every world is in (frictional) contact rather than sliding freely through the clearance.

    Returns:
        ``{"solver", "worlds", "env_frames_per_s", "stable", "final_depth_m", "mass_scale"}`` where
        ``env_frames_per_s = B * frames / median_wall_time``, ``final_depth_m`` is the mean depth of the
        peg's bottom below the hole entry [m] after the last frame, and ``stable`` says every world stayed
        finite, centred (``|x|, |y| < 1 mm``), inside the hole and moved down.

    Raises:
        ValueError: on a bad argument. RuntimeError: when Newton cannot run this solver here.
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    for name, v in (("num_worlds", num_worlds), ("frames", frames), ("substeps", substeps)):
        if int(v) != v or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    if not (math.isfinite(mass_scale) and mass_scale > 0.0):
        raise ValueError(f"mass_scale must be finite and > 0, got {mass_scale!r}")
    if not math.isfinite(lateral_force):
        raise ValueError(f"lateral_force must be finite, got {lateral_force!r}")
    import newton

    with wp.ScopedDevice(device):
        model, z0 = _build_model(num_worlds, mass_scale, solver, device)
        sim = _make_solver(model, solver)
        pipeline = newton.CollisionPipeline(model)
        contacts = pipeline.contacts()
        state_0, state_1 = model.state(), model.state()
        control = model.control()
        dt = FRAME_DT / substeps
        mass = PEG_MASS * mass_scale
        inertia = mass / 12.0 * (4.0 * PEG_HALF[0] ** 2 + 4.0 * PEG_HALF[2] ** 2)
        d_rot = D_LIN / mass * inertia
        push = wp.vec3(lateral_force, 0.0, -PUSH)

        def run(n: int):
            nonlocal state_0, state_1
            for _ in range(n * substeps):
                wp.launch(_push_and_damp, dim=model.body_count, inputs=[state_0.body_qd, push, D_LIN, d_rot],
                          outputs=[state_0.body_f])
                pipeline.collide(state_0, contacts)
                sim.step(state_0, state_1, control, contacts, dt)
                state_0, state_1 = state_1, state_0
            wp.synchronize_device(device)

        run(20)
        times = []
        for _ in range(3):
            t = time.perf_counter()
            run(frames)
            times.append(time.perf_counter() - t)
        q = state_0.body_q.numpy()
    p = q[:, :3]
    finite = bool(np.isfinite(q).all())
    bottom_depth = -(p[:, 2] - PEG_HALF[2])  # depth of the peg's bottom below the entry [m]
    stable = finite and bool((np.abs(p[:, :2]) < 1.0e-3).all() and (p[:, 2] < z0 - 1.0e-4).all()
                             and (bottom_depth > 0.0).all() and (bottom_depth < HOLE_DEPTH + 1.0e-3).all())
    return {
        "solver": solver,
        "worlds": int(num_worlds),
        "env_frames_per_s": num_worlds * frames / statistics.median(times),
        "stable": stable,
        "final_depth_m": float(bottom_depth.mean()) if finite else float("nan"),
        "mass_scale": float(mass_scale),
    }


class RoundChunk:
    """B Newton worlds of the round peg-in-hole of ``make_task("peg_in_hole")`` (``bench/fair.py``).

    The peg a cylinder (``mujoco_reference.PEG_RADIUS``, 30 mm), the hole a regular ``sides``-gon of
    overlapping boxes (the same hole as the MuJoCo reference) over a floor box; mass 0.1 kg x ``mass_scale``
    with inertia 2e-5 kg m^2 x ``mass_scale``; damping (eq. 3.7) as an explicit applied force as in
    ``newton_peg_in_hole``; penalty contact ``K_P`` / ``K_D`` / ``MU``.
    """

    def __init__(self, x0: np.ndarray, sides: int, solver: str, mass_scale: float, device: str = "cpu"):
        import newton

        from warp_assembly.bench import mujoco_reference as mj

        self.device = device
        B = x0.shape[0]
        builder = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
        world = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0))
        cfg = newton.ModelBuilder.ShapeConfig(mu=MU, ke=K_P, kd=K_D, kf=1.0e4, gap=1.0e-3, density=0.0)
        ro = mj.PLATE_HALF
        wall_half_h = 0.5 * (mj.ENTRY_Z - mj.FLOOR_Z)
        wall_z = 0.5 * (mj.ENTRY_Z + mj.FLOOR_Z)
        half_t = ro * math.tan(math.pi / sides) * 1.05
        half_r = 0.5 * (ro - mj.HOLE_RADIUS)
        for k in range(sides):
            a = 2.0 * math.pi * k / sides
            c = mj.HOLE_RADIUS + half_r
            world.add_shape_box(-1, xform=wp.transform(wp.vec3(c * math.cos(a), c * math.sin(a), wall_z),
                                                        wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), a)),
                                hx=half_r, hy=half_t, hz=wall_half_h, cfg=cfg)
        fl = 0.5 * (mj.FLOOR_Z - mj.PLATE_BOTTOM)
        world.add_shape_box(-1, xform=wp.transform(wp.vec3(0.0, 0.0, mj.FLOOR_Z - fl), wp.quat_identity()),
                            hx=ro, hy=ro, hz=fl, cfg=cfg)
        self.mass = mj.MASS * mass_scale
        self.inertia = mj.INERTIA * mass_scale
        peg = world.add_body(xform=wp.transform(wp.vec3(0.0, 0.0, 0.03), wp.quat_identity()), mass=self.mass,
                             inertia=wp.mat33(np.eye(3) * self.inertia), lock_inertia=True, label="peg")
        world.add_shape_cylinder(peg, radius=mj.PEG_RADIUS, half_height=mj.PEG_HALF_LENGTH, cfg=cfg)
        builder.replicate(world, B)
        with wp.ScopedDevice(device):
            self.model = builder.finalize(device=device)
            self.solver = _make_solver(self.model, solver)
            self.pipeline = newton.CollisionPipeline(self.model)
            self.contacts = self.pipeline.contacts()
            self.s0, self.s1 = self.model.state(), self.model.state()
            self.control = self.model.control()
            q = np.concatenate([x0[:, :3], x0[:, 4:7], x0[:, 3:4]], 1).astype(np.float32)  # Warp: xyz + (x, y, z, w)
            self.s0.body_q.assign(q)
            self.s0.body_qd.zero_()
        self.d_rot = mj.D_ROT
        self.peg_shapes = self.model.shape_body.numpy()

    def frame(self, wrench: np.ndarray, substeps: int, dt: float) -> None:
        """One frame of ``substeps`` steps under the (B, 6) wrench ``[f, tau]`` (held), damping added per step."""
        with wp.ScopedDevice(self.device):
            f = wp.array(wrench.astype(np.float32), dtype=wp.spatial_vector)
            for _ in range(substeps):
                wp.launch(_wrench_and_damp, dim=self.model.body_count, inputs=[self.s0.body_qd, f, D_LIN, self.d_rot],
                          outputs=[self.s0.body_f])
                self.pipeline.collide(self.s0, self.contacts)
                self.solver.step(self.s0, self.s1, self.control, self.contacts, dt)
                self.s0, self.s1 = self.s1, self.s0

    def pose(self) -> np.ndarray:
        """(B, 7) poses in the thesis' order."""
        q = self.s0.body_q.numpy()
        return np.concatenate([q[:, :3], q[:, 6:7], q[:, 3:6]], 1)

    def lin_vel(self) -> np.ndarray:
        return self.s0.body_qd.numpy()[:, :3]

    def touching(self) -> np.ndarray:
        """(B,) bool: the world has a rigid contact with negative separation (after the last collide)."""
        self.pipeline.collide(self.s0, self.contacts)
        n = int(self.contacts.rigid_contact_count.numpy()[0])
        out = np.zeros(self.model.body_count, bool)
        if n == 0:
            return out
        c = self.contacts
        s0 = c.rigid_contact_shape0.numpy()[:n]
        s1 = c.rigid_contact_shape1.numpy()[:n]
        p0 = c.rigid_contact_point0.numpy()[:n]
        p1 = c.rigid_contact_point1.numpy()[:n]
        nrm = c.rigid_contact_normal.numpy()[:n]
        m0 = c.rigid_contact_margin0.numpy()[:n]
        m1 = c.rigid_contact_margin1.numpy()[:n]
        q = self.s0.body_q.numpy()

        def world_point(shape, p):
            b = self.peg_shapes[shape]
            w = p.copy()
            dyn = b >= 0
            if dyn.any():
                from scipy.spatial.transform import Rotation

                X = q[b[dyn]]
                w[dyn] = Rotation.from_quat(X[:, 3:7]).apply(p[dyn]) + X[:, :3]
            return w, b

        w0, b0 = world_point(s0, p0)
        w1, b1 = world_point(s1, p1)
        dist = np.einsum("ij,ij->i", nrm, w1 - w0) - m0 - m1
        body = np.maximum(b0, b1)
        hit = (dist < 0.0) & (body >= 0)
        out[body[hit]] = True
        return out


def newton_round_chunk(x0: np.ndarray, sides: int, solver: str, mass_scale: float, device: str = "cpu") -> RoundChunk:
    return RoundChunk(x0, sides, solver, mass_scale, device)


@wp.kernel
def _wrench_and_damp(body_qd: wp.array(dtype=wp.spatial_vector), wrench: wp.array(dtype=wp.spatial_vector),
                     d_lin: float, d_rot: float, body_f: wp.array(dtype=wp.spatial_vector)):
    # the schedule's wrench at the centre of mass plus explicit eq. 3.7 damping (Newton has no linear one)
    tid = wp.tid()
    qd = body_qd[tid]
    f = wrench[tid]
    body_f[tid] = wp.spatial_vector(wp.spatial_top(f) - d_lin * wp.spatial_top(qd),
                                    wp.spatial_bottom(f) - d_rot * wp.spatial_bottom(qd))
