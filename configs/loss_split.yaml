# The held-out loss of sweeps' skills split into pushing and let-go steps (skill_model/loss_split.py):
#   python scripts/loss_split.py "sweep_dirs=[outputs/reproduce/full/5.1/sweep_k_default,outputs/reproduce/full/5.1/sweep_features_default]"
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
sweep_dirs: ???        # sweep folders laid out seed_<s>/<model>/checkpoint.pt (eval_skill.py --multirun --config-name sweep/<name>)
step: 1                # recorded steps between pivots: 1 scores every step, as the training sampler draws any step
threads: 1             # torch intra-op threads
device: cpu            # "cuda:0" where there is one

hydra:
  run:
    dir: outputs/loss_split/${now:%Y-%m-%d_%H-%M-%S}
