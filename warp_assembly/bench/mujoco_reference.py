"""Native MuJoCo reference for the simulator benchmark: the round peg-in-hole of ``make_task("peg_in_hole")``.

The same IndustReal 8 mm pair as ``warp_assembly``'s task (peg 7.986 mm x 30 mm, hole 8.1 mm wide and 20 mm
deep in a 40 mm plate, A at the peg's centre, O the task's origin), zero gravity, the same mass (0.1 kg) and
inertia (2e-5 kg m^2), the same eq. 3.7 damping (``d_lin`` 2000 N s/m, ``d_rot`` 5 N m s as per-DoF
``dof_damping`` of the free joint, integrated implicitly by ``implicitfast``), the same 5 ms step
(2 per 10 ms frame), Coulomb friction 0.8 and the wrench ``f_h`` applied at A with O's axes
(``xfrc_applied``, the same convention as ``f_h``).

What differs, because MuJoCo collides convex shapes only: the round hole is a regular ``sides``-gon (its
flats at the hole's radius, default 24 sides, so its corners are 0.9 % wider) made of ``sides``
overlapping boxes, and the hole's floor is a plane (so a cylinder on it gets MuJoCo's native multi-point
cylinder-plane contact); cylinder-box pairs use MuJoCo's convex collider with ``multiccd`` (several points
per pair). Contact is MuJoCo's soft constraint (``solref`` / ``solimp``), not a per-sample penalty spring:
see ``SOLREF`` for how close it gets.
"""

from __future__ import annotations

import math

import numpy as np

PEG_RADIUS = 0.007986 / 2
HOLE_RADIUS = 0.0081 / 2
PEG_HALF_LENGTH = 0.015
ENTRY_Z = 0.005  # hole entry (plate top) in O [m]
FLOOR_Z = -0.015  # hole floor in O [m]
PLATE_HALF = 0.02  # half width of the plate [m]
PLATE_BOTTOM = -0.02
MASS = 0.1
INERTIA = 2.0e-5
D_LIN = 2000.0
D_ROT = 5.0
MU = 0.8
TIMESTEP = 0.005
# MuJoCo's direct (negative) solref: stiffness and damping of the constraint's reference acceleration,
# per unit of the contact's effective mass. 2e5 N/m and 50 N s/m at the peg's 0.1 kg -> 2e6, 500. With
# impedance near 1 (solimp 0.99) the constraint then behaves as that spring-damper.
SOLREF = (-2.0e6, -500.0)
SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)


def peg_in_hole_xml(sides: int = 24, solref=SOLREF, solimp=SOLIMP, multiccd: bool = True) -> str:
    """MJCF of one world: the plate (floor plane + ``sides`` wall boxes) and the free peg."""
    ro = PLATE_HALF
    wall_half_h = 0.5 * (ENTRY_Z - FLOOR_Z)
    wall_z = 0.5 * (ENTRY_Z + FLOOR_Z)
    half_t = ro * math.tan(math.pi / sides) * 1.05  # overlapping: the hole is exactly the polygon
    half_r = 0.5 * (ro - HOLE_RADIUS)
    geoms = []
    for k in range(sides):
        a = 2.0 * math.pi * k / sides
        c = HOLE_RADIUS + half_r
        geoms.append(f'<geom type="box" size="{half_r} {half_t} {wall_half_h}" pos="{c * math.cos(a)} {c * math.sin(a)} '
                     f'{wall_z}" euler="0 0 {math.degrees(a)}"/>')
    # the floor: a plane at the hole's bottom (only reachable through the hole), and the plate below it
    geoms.append(f'<geom type="plane" size="{ro} {ro} 0.001" pos="0 0 {FLOOR_Z}"/>')
    sr = " ".join(str(v) for v in solref)
    si = " ".join(str(v) for v in solimp)
    flag = '<flag multiccd="enable"/>' if multiccd else ""
    return f"""
<mujoco model="peg_in_hole">
  <compiler angle="degree"/>
  <option timestep="{TIMESTEP}" gravity="0 0 0" integrator="implicitfast" cone="elliptic">{flag}</option>
  <default><geom friction="{MU} 0.005 0.0001" solref="{sr}" solimp="{si}" condim="3"/></default>
  <worldbody>
    {chr(10).join(geoms)}
    <body name="peg" pos="0 0 0.03">
      <freejoint name="free"/>
      <inertial pos="0 0 0" mass="{MASS}" diaginertia="{INERTIA} {INERTIA} {INERTIA}"/>
      <geom type="cylinder" size="{PEG_RADIUS} {PEG_HALF_LENGTH}"/>
    </body>
  </worldbody>
  <sensor><contact body1="peg" data="found" num="1"/></sensor>
</mujoco>
"""


def build_model(sides: int = 24, solref=SOLREF, solimp=SOLIMP, multiccd: bool = True):
    """The compiled ``MjModel`` with the eq. 3.7 damping on the free joint's six DoFs."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(peg_in_hole_xml(sides, solref, solimp, multiccd))
    m.dof_damping[:3] = D_LIN
    m.dof_damping[3:6] = D_ROT  # free joint: angular DoFs in the body frame; isotropic, so the same
    return m


def run_rollout(starts: np.ndarray, schedule: np.ndarray, substeps: int = 2, threads: int = 1, sides: int = 24,
                model=None):
    """Step B MuJoCo worlds through a per-frame wrench schedule with ``mujoco.rollout`` (native, threaded).

    Args:
        starts: (B, 7) poses ``[x, y, z, qw, qx, qy, qz]`` of A in O (MuJoCo's free-joint qpos order).
        schedule: (T, B, 6) wrench ``[f, tau]`` per frame, held over its ``substeps`` steps.
        threads: rollout threads (one ``MjData`` each).

    Returns:
        ``(state, found, seconds)``: the full physics state after every frame (T, B, nstate), the contact
        sensor's "found" per frame (T, B) and the wall time of the rollout call.
    """
    import time

    import mujoco
    from mujoco import rollout

    m = model if model is not None else build_model(sides)
    B = starts.shape[0]
    T = schedule.shape[0]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(m, spec)
    d = mujoco.MjData(m)
    init = np.zeros((B, nstate))
    for b in range(B):
        mujoco.mj_resetData(m, d)
        d.qpos[:7] = starts[b]
        mujoco.mj_getState(m, d, init[b], spec)
    # control: xfrc_applied of every body (world + peg), the peg's row = the schedule, held per substep
    nbody = m.nbody
    ctrl = np.zeros((B, T * substeps, nbody * 6))
    sched = np.repeat(np.transpose(schedule, (1, 0, 2)), substeps, axis=1)
    ctrl[:, :, 6:12] = sched
    datas = [mujoco.MjData(m) for _ in range(max(threads, 1))]
    with rollout.Rollout(nthread=max(threads, 1)) as r:
        t = time.perf_counter()
        state, sensordata = r.rollout(m, datas, init, ctrl, control_spec=mujoco.mjtState.mjSTATE_XFRC_APPLIED,
                                      nstep=T * substeps)
        seconds = time.perf_counter() - t
    state = state[:, substeps - 1::substeps]  # after each frame
    found = sensordata[:, substeps - 1::substeps, 0]
    return np.transpose(state, (1, 0, 2)), np.transpose(found, (1, 0)), seconds
