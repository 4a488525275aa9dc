# Teleoperated demonstrations with a teach device (thesis section 3.2.3): scripts/teleoperate.py
defaults:
  - task: toy_brick      # configs/task/: task=peg_in_hole | satellite_cube | mesh_pair
  - _self_
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)

task_kwargs: {}          # extra keyword arguments for make_task, over the task config's kwargs
device: cpu            # simulator device ("cuda:0" where there is one)
input: keyboard        # keyboard | spacemouse (pip install 'compliant-assembly[spacemouse]')
n_demos: 10
dataset: data/teleop_${task.name}.hdf5   # relative to the directory you launch from; appended to
seed: 0

teach_device:
  force_max: null      # [N]; null: the task's force_limit (toy brick: 34 N)
  torque_max: null     # [N m]; null: the task's torque_limit (toy brick: 3.4 N m)
  gain: 1.0            # the bound is reached at 1/gain of full displacement
  deadband: 0.05       # normalised displacement ignored around the device's rest
  axis_signs: [1, 1, 1, 1, 1, 1]
  keyboard_step: 0.25  # displacement added per key press (keyboard input)

session:
  max_duration_s: 120.0
  realtime: true
  wait_for_motion: true
  valid_fraction: 0.1
  view_every: 2

viewer:                # the session is always recorded to teleop.rrd in the run folder; the live view:
  mode: auto           # auto | native | web | none. auto: the native Rerun viewer where there is a display and
                       # its executable, else the web viewer served from here (URL printed), else none
  bind_ip: 127.0.0.1   # web: 127.0.0.1 serves this machine (SSH: forward the two ports); 0.0.0.0 serves all
  web_port: 9090       # web: the viewer page; a taken port is replaced by a free one (0: any free port)
  grpc_port: 9876      # the stream the viewer reads (native: a viewer already listening there is reused)

hydra:
  run:
    dir: outputs/teleoperate/${now:%Y-%m-%d_%H-%M-%S}
