robots:
- ur10
- lwa4p
- kr16_2
n_single: 2000
batch: 100000
batch_repeats: 7
fused_gamma: 10.0
seed: 0
torch_threads: 1
mappings:
- name: ji
- name: jt
- name: dls
  alpha: 0.1
- name: sdls
- name: fd
  gamma: 10.0
