robots:
- ur10
- lwa4p
- kr16_2
steps: 1000
overshoot: 0.15
refine_halfwidth: 0.1
refine_points: 2001
endpoints:
  ur10:
    q_a:
    - 0.3
    - -1.2
    - 0.0
    - -1.0
    - 1.2
    - 0.4
    joint_a: 2
    q_b:
    - 1.0
    - -0.8
    - 1.5
    - -1.3
    - 0.0
    - -0.6
    joint_b: 4
  lwa4p:
    q_a:
    - 0.3
    - 0.6
    - 0.0
    - 0.5
    - 1.0
    - 0.4
    joint_a: 2
    q_b:
    - 1.0
    - 0.9
    - 1.2
    - -0.6
    - 0.0
    - -0.6
    joint_b: 4
  kr16_2:
    q_a:
    - 0.3
    - -1.2
    - -0.05
    - 0.5
    - 1.0
    - 0.4
    joint_a: 2
    q_b:
    - 1.0
    - -0.6
    - 0.8
    - -0.6
    - 0.0
    - -0.6
    joint_b: 4
mappings:
- name: ji
- name: jt
- name: dls
  alpha: 0.1
- name: fd
  gamma: 1.0
- name: fd
  gamma: 10.0
- name: fd
  gamma: 100.0
- name: fd
  gamma: 1000.0
