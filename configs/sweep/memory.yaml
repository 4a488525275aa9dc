# @package _global_
# Fig. 5.5: sequence memory N (BPTT steps, 10 ms to 5 s at 100 Hz), k = 8, 15e3 parameters.
defaults:
  - base
  - _self_
sweep_name: memory
skill:
  k: 8
hydra:
  sweeper:
    params:
      train.memory: 1,5,10,25,50,100,500
