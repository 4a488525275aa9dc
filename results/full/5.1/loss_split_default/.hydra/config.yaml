sweep_dirs:
- /work/main/outputs/reproduce/full/5.1/sweep_k_default
- /work/main/outputs/reproduce/full/5.1/sweep_memory_default
- /work/main/outputs/reproduce/full/5.1/sweep_features_default
- /work/main/outputs/reproduce/full/5.1/sweep_quality_default
- /work/main/outputs/reproduce/full/5.1/sweep_baselines_default
step: 1
threads: 1
device: cpu
