# Overrides of the task's SimParams (warp_assembly/sim/params.py); empty = the task's defaults.
overrides: {}
device: cpu
threads: null
