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
