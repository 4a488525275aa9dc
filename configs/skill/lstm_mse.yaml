# Baseline of section 3.3.2: the same LSTM with a deterministic head trained on the mean squared error.
defaults:
  - lstm_mdn
  - _self_
head: mse
