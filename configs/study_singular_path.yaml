# Fig. 5.10 / 2.5: sigma_min / sigma_max along a joint-space line between two singular configurations
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
robots: [ur10, lwa4p, kr16_2]
steps: 1000                # samples along the whole path
overshoot: 0.15            # fraction of the path continued beyond each singular end
refine_halfwidth: 0.1      # [rad] grid search that snaps joint_a / joint_b onto the singularity
refine_points: 2001
endpoints:                 # seeds [rad]: an elbow singularity (a) and a wrist singularity (b)
  ur10:   {q_a: [0.3, -1.2, 0.0, -1.0, 1.2, 0.4], joint_a: 2, q_b: [1.0, -0.8, 1.5, -1.3, 0.0, -0.6], joint_b: 4}
  lwa4p:  {q_a: [0.3, 0.6, 0.0, 0.5, 1.0, 0.4], joint_a: 2, q_b: [1.0, 0.9, 1.2, -0.6, 0.0, -0.6], joint_b: 4}
  kr16_2: {q_a: [0.3, -1.2, -0.05, 0.5, 1.0, 0.4], joint_a: 2, q_b: [1.0, -0.6, 0.8, -0.6, 0.0, -0.6], joint_b: 4}
mappings:
  - {name: ji}
  - {name: jt}
  - {name: dls, alpha: 0.1}
  - {name: fd, gamma: 1.0}
  - {name: fd, gamma: 10.0}
  - {name: fd, gamma: 100.0}
  - {name: fd, gamma: 1000.0}

hydra:
  run:
    dir: outputs/study_singular_path/${now:%Y-%m-%d_%H-%M-%S}
