sweep_dir: /work/main/outputs/reproduce/full/5.1/sweep_memory_default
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
threads: 1
device: cpu
