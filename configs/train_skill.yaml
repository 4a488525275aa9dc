# Train one skill model (thesis sections 3.3.3-3.3.4): scripts/train_skill.py dataset=PATH
# Pick the architecture with skill=lstm_mdn | lstm_mse | gru_mdn | mlp_mdn (configs/skill/).
# A killed run resumes exactly when re-launched into its folder: ... hydra.run.dir=<that folder>
defaults:
  - _self_
  - skill: lstm_mdn
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)

dataset: ???           # HDF5 file written by warp_assembly.demos.dataset.write_demos
train_mask: train      # filter key of the training demos (q0_q1 ... q3_inf for section 5.1.6), or a union q0_q1+q1_q2;
                       # valid_mask's demos are always removed from it
valid_mask: valid      # filter key of the held-out demos of the learning curve
seed: 0                # the one seed: weights, sampler, held-out set and dropout all derive from it
threads: 2             # torch intra-op threads (nn.LSTM on CPU gains little beyond 2)
device: cpu            # "cuda:0" where there is one
resume: true           # continue from <run dir>/checkpoint.pt if it exists
reuse_trained: null    # a folder: copy a finished run below it with the same training inputs instead of training
                       # again (skill_model/reuse.py; scripts/reproduce.py passes its 5.1 folder)
progress: true

train:
  memory: 25           # N: inputs per sample N + 1 (section 5.1.4)
  iterations: 20000
  batch_size: 128
  lr: 5.0e-4
  grad_clip: 1.0       # max global gradient norm
  eval_interval: 250   # iterations between held-out evaluations (one curve row each)
  checkpoint_interval: 1000
  eval_samples: 4096   # fixed held-out subsequences for the curve
  patience: null       # stop after this many evaluations without improving by min_delta
  min_delta: 1.0e-3
  wrench_input_noise: 0.0  # std (standardised units) of noise on the fed-back f_h inputs; labels stay clean
                           # (against the persistence shortcut, docs/imitation_fidelity.md)

hydra:
  run:
    dir: outputs/train_skill/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/train_skill/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
