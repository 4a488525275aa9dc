# Fig. 5.5's held-out loss with every memory N scored on the same samples (skill_model/shared_samples.py):
#   python scripts/memory_loss.py sweep_dir=PATH seeds=[0,2,3] memories=[1,5,10,25,50,100]
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
sweep_dir: ???         # a memory sweep's folder: seed_<s>/memory_<N>/checkpoint.pt (eval_skill.py --config-name sweep/memory)
seeds: ???             # the training seeds to compare, e.g. [0, 2, 3]
memories: ???          # the memories N to compare, e.g. [1, 5, 10, 25, 50, 100]; the longest sets the shared pivots
step: 1                # recorded steps between pivots: 1 scores every step, as the training sampler draws any step
                       # (a coarser step scores fewer steps of a heavy-tailed loss: noisier means)
closed_loop_s: 12.0    # [s] the carried loss (state from the demo's start, as in closed loop) is summarised over the
                       # demos' first closed_loop_s seconds: the success rates' shorter limit
plot_s: 20.0           # [s] how far into the demos carried_loss.png reaches
threads: 1             # torch intra-op threads
device: cpu            # "cuda:0" where there is one

hydra:
  run:
    dir: outputs/memory_loss/${now:%Y-%m-%d_%H-%M-%S}
