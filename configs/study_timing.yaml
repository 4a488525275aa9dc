# Fig. 5.14: execution time of q_ddot = [] f (f = 1, random q) per mapping, batch size 1 and batched
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
robots: [ur10, lwa4p, kr16_2]
n_single: 2000             # batch-1 calls per mapping (eager torch costs ~0.3-0.6 ms each here)
batch: 100000
batch_repeats: 7
fused_gamma: 10.0          # adds the fused Warp FD path; null to skip
seed: 0
torch_threads: 1           # single-threaded like the thesis' C++ loop; the CPU is shared
mappings:
  - {name: ji}
  - {name: jt}
  - {name: dls, alpha: 0.1}
  - {name: sdls}
  - {name: fd, gamma: 10.0}

hydra:
  run:
    dir: outputs/study_timing/${now:%Y-%m-%d_%H-%M-%S}
