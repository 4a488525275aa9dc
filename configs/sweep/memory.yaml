# @package _global_
# Fig. 5.5: sequence memory N, k = 8, 15e3 parameters. N counts the skill's steps (skill.stride frames each): at the
# default stride 10 (10 Hz) N = 1..100 spans 0.1 s to 10 s; the thesis' N = 1..500 at 100 Hz spanned 10 ms to 5 s
# (its 5 s window is N = 50 here). N = 500 (50 s) cannot be trained: no toy-brick demonstration is that long.
defaults:
  - base
  - _self_
sweep_name: memory
skill:
  k: 8
hydra:
  sweeper:
    params:
      train.memory: 1,5,10,25,50,100
