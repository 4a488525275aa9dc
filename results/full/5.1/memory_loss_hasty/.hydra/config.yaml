sweep_dir: /work/main/outputs/reproduce/full/5.1/sweep_memory_hasty
seeds:
- 0
- 2
- 3
memories:
- 1
- 5
- 10
- 25
- 50
- 100
step: 1
closed_loop_s: 12.0
plot_s: 20.0
threads: 1
device: cpu
