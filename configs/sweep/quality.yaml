# @package _global_
# Fig. 5.7: demonstration quality, training on duration quartiles of the training set (and all of it);
# the learning curve uses the held-out split (the dataset's quartile masks span train and valid demos, so the
# thesis' Q1-of-the-evaluation-set curve would leak training demos into it).
defaults:
  - base
  - _self_
sweep_name: quality
valid_mask: valid
hydra:
  sweeper:
    params:
      train_mask: q0_q1,q1_q2,q2_q3,q3_inf,train
