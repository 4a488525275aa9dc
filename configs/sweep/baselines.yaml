# @package _global_
# Section 3.3 baselines on the same evaluation: deterministic LSTM (MSE), memoryless MDN (N = 0), GRU-MDN,
# against the LSTM-MDN.
defaults:
  - base
  - _self_
sweep_name: baselines
hydra:
  sweeper:
    params:
      skill: lstm_mdn,lstm_mse,mlp_mdn,gru_mdn
