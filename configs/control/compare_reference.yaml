# @package _global_
# FDCC next to cartesian_controllers (scripts/compare_fdcc_reference.py, docs/fdcc.md): settling to static targets
# from random starts. Every variant is reference_compliance_control() (the reference's compliance controller with
# its shipped gains: stiffness 500 N/m / 20 N m/rad, p 0.05 / 1.5, d 0.005, error_scale 0.5) with `changes`.
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
robots: [ur10, kr16_2, lwa4p]
starts: 200            # random starts per robot (all variants of a robot share them)
joint_spread: 0.5      # [rad] target joints = start + U(-s, s)
start_margin: 0.3      # [rad] starts this far inside the limits (and within [-2.5, 2.5])
duration: 10.0         # [s] per run, at the robot's command rate
position_tol: 1.0e-3   # [m]   settled: the arm's pose error stays below both to the end
rotation_tol: 1.0e-2   # [rad]
thesis: &thesis        # Algorithm 1 as the thesis states it: eq. 5.1 model, measured q / q_dot, no clamp, base axes
  virtual_model: dominance
  gamma: 100.0
  feedback: measured
  max_position_error: .inf
  max_rotation_error: .inf
  stiffness_frame: base
  joint_limit_velocity: drop
variants:
  - {name: reference, changes: {}}
  - {name: "model: dominance γ=100", changes: {virtual_model: dominance, gamma: 100.0}}
  - {name: "no error clamp", changes: {max_position_error: .inf, max_rotation_error: .inf}}
  - {name: "no velocity decay", changes: {velocity_decay: 1.0}}
  - {name: "semi-implicit (Table 4.3 order)", changes: {integration: accumulating}}
  - {name: "instantaneous (Table 4.2)", changes: {integration: instantaneous, velocity_decay: 1.0}}
  - {name: "feedback: measured q, q_dot", changes: {feedback: measured}}
  - {name: "feedback: virtual", changes: {feedback: virtual}}
  - {name: "dt = 0.01 s", changes: {dt: 0.01}}
  # the thesis' Table 4.2 with the reference's gains, and with K_P giving the same nominal decay rate per virtual
  # second as the reference's damped axes (ideal_rates(): 3.26 1/s linear, 2.63 1/s angular at dt = 0.02 s)
  - {name: "thesis 4.2, same gains", changes: {<<: *thesis, integration: instantaneous, velocity_decay: 1.0}}
  - {name: "thesis 4.2, matched K_P", changes: {<<: *thesis, integration: instantaneous, velocity_decay: 1.0,
                                              K_P: [0.326, 0.326, 0.326, 6.58, 6.58, 6.58], K_D: 0.0}}
  # Table 4.3 with D giving the reference's nominal damping (K_P D = -ln(0.9)/dt + K_D K per axis), as the
  # thesis states it (measured q_dot) and with the controller's own q_dot (the repository's Fig. 5.19 run)
  - {name: "thesis 4.3, measured q_dot", changes: {<<: *thesis, integration: accumulating, velocity_decay: 1.0,
                                                 K_D: 0.0, D: [260.8, 260.8, 260.8, 7.03, 7.03, 7.03]}}
  - {name: "thesis 4.3, virtual q_dot", changes: {<<: *thesis, integration: accumulating, velocity_decay: 1.0,
                                                K_D: 0.0, D: [260.8, 260.8, 260.8, 7.03, 7.03, 7.03],
                                                feedback: virtual}}
servo: {bandwidth_hz: 20.0, damping_ratio: 1.0, substeps: 8, latency_cycles: 1}
bootstrap: 2000
smoke: false           # true: 1 s runs
hydra:
  run:
    dir: outputs/compare_reference/${now:%Y-%m-%d_%H-%M-%S}
