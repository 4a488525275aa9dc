# Baseline: a GRU encoder (the head reads h_t only) with the MDN head.
defaults:
  - lstm_mdn
  - _self_
cell: gru
