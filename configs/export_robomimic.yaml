# A dataset's copy for robomimic, at a skill's stride (docs/datasets.md): scripts/export_robomimic.py DATASET
dataset: ???           # the 100 Hz dataset (layout 1 or 2; also accepted as the first positional argument)
out: null              # the export's path; null: <dataset stem>_robomimic_s<stride>.hdf5 beside the dataset
stride: 10             # source frames per export step: the skill's stride (10 Hz on 100 Hz data)
normalise: true        # actions and obs/f_h_prev divided by the action scale, into [-1, 1] (robomimic's GMM head
                       # squashes its means into that range)
all_phases: false      # true: every phase j = 0 .. stride-1 of each demo as its own demo (stride times the windows)
action_scale: null     # [f, f, f, tau, tau, tau] [N, N m]: the teach device's bounds, for a file that stores none
                       # (layout 1, teleoperation); null: the file's

hydra:
  run:
    dir: outputs/export_robomimic/${now:%Y-%m-%d_%H-%M-%S}
