# Fit a contact parameter to a recorded trajectory by gradient descent through wp.Tape: scripts/fit_contact_params.py
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
device: cpu              # "cuda:0" where there is one
task_kwargs:             # peg_in_hole (the sliding case needs its flat plate top)
  shape: round
  size: 8mm
parameter: mu            # mu | k_p | d_lin
true_value: 0.5          # the value the fused AssemblySim records the reference with
initial: 0.8             # the wrong starting guess
case:
  worlds: 4
  frames: 80             # 100 Hz frames
  press: 5.0             # [N] normal force onto the plate
  push: 10.0             # [N] tangential push (> mu * press: the pegs slide)
  radius: 0.011          # [m] from the hole's axis
fit:
  iterations: 30
  lr: 0.1                # Adam step on log(value)
  lr_decay: 0.9          # per iteration
  rot_weight: 0.0        # [m^2] weight of the orientation error in the loss

hydra:
  run:
    dir: outputs/fit_contact_params/${now:%Y-%m-%d_%H-%M-%S}
