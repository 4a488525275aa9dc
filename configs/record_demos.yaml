# Record demonstrations with the human-like scripted operators (thesis 3.2.4): scripts/record_demos.py
defaults:
  - task: toy_brick      # configs/task/: task=peg_in_hole | satellite_cube | mesh_pair
  - operator: default
  - _self_
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)

task_kwargs: {}          # extra keyword arguments for make_task, over the task config's kwargs
device: cpu              # simulator and operators ("cuda:0" where there is one)
num_demos: 64            # successful demonstrations to keep (failed trials are discarded, as in the thesis)
num_worlds: 128          # B worlds in lockstep; finished ones are refilled with new trials
num_operators: 12        # people in the session; trial j goes to operator j mod N
max_duration_s: 60.0     # a trial not assembled by then is discarded
settle_frames: 10        # frames recorded after success (still assembled on the last one)
seed: 0
drain: true              # once enough succeeded, let the running trials end and keep the first num_demos by trial,
                         # so no slow trial is cut off; false: stop at once, as datasets recorded before 2026-12-17
session_experience: true # trial j's person has done j // num_operators trials before it; false: as recorded before
                         # 2026-12-17, when a batch's trials all saw the count before the batch (the first num_worlds: novices)
dataset: data/demos_${task.name}.hdf5   # relative to the launch directory; appended to (the same session relaunched adds only its missing demos)
write_every: 250         # append to the dataset every this many demos (a crash loses at most these)
valid_fraction: 0.1
progress: true           # a progress bar (false: none, as in the reproduction's job logs)
torch_threads: 1         # the operators' small tensor ops run fastest single-threaded on a busy CPU

demonstrator:
  max_latency_s: 0.2
  trial_force_scale: [0.85, 1.15]
  trial_time_scale: [0.8, 1.25]

hydra:
  run:
    dir: outputs/record_demos/${now:%Y-%m-%d_%H-%M-%S}
