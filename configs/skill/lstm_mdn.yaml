# The thesis' skill model (Fig. 3.15): one LSTM layer, MDN head on [h_t, c_t].
cell: lstm             # lstm | gru | mlp (memoryless)
head: mdn              # mdn | mse (deterministic baseline)
k: 4                   # Gaussian kernels (section 5.1.3)
units: null            # m; null: chosen so the model has param_budget parameters
units_of_k: null       # null: the units this k's budget gives; K: the units the budget gives k = K (the LSTM
                       # held fixed while the head grows: the k_units sweep, docs/skill_model.md)
param_budget: 15000    # section 5.1.1
budget_exceptions: {1: 50000, 2: 30000}   # Fig. 5.4: k = 1 and 2 needed bigger models; {} for none
features: x,x_dot,f_h  # x | x_dot | x,x_dot | x,x_dot,f_h (section 5.1.5)
dropout: 0.1           # on the encoding, section 5.1.3
sigma_floor: 1.0e-3    # sigma = sigma_floor + exp(z), standardised units
stride: 10             # recorded steps per network step: the skill ticks at 10 Hz on 100 Hz data (section 3.3.5,
                       # 5-20 Hz); at stride 1 it learns f_h_{t+1} ≈ f_h_t and sits in its pause mode in closed loop
start_padding: 0       # rest rows (network steps, <= memory N) before each demo in training, and as many to
                       # prime inference: the demos' first N·stride steps become labels (docs/imitation_fidelity.md)
wrench_pairing: same_frame  # training rows: same_frame pairs each recorded state with the wrench applied after it (eq. 3.8 on
                       # the frames; the shipped skills); previous_step with the previous network step's wrench, as the
                       # closed loop does: it learns to continue the push it sees in the twist and assembled 0 of 600
                       # held-out starts (docs/skill_model.md, "Which wrench with which state")
