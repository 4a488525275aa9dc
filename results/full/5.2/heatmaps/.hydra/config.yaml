robots:
- ur10
- lwa4p
- kr16_2
n_configs: 100000
seed: 0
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
