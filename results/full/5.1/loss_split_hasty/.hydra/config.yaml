sweep_dirs:
- /work/main/outputs/reproduce/full/5.1/sweep_k_hasty
- /work/main/outputs/reproduce/full/5.1/sweep_memory_hasty
- /work/main/outputs/reproduce/full/5.1/sweep_features_hasty
- /work/main/outputs/reproduce/full/5.1/sweep_quality_hasty
- /work/main/outputs/reproduce/full/5.1/sweep_baselines_hasty
step: 1
threads: 1
device: cpu
