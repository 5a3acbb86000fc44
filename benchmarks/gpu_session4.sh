#!/usr/bin/env bash
# Device call of 2026-12-12, session 3 (about 9.5 min): what the earlier calls left unmeasured for
# issue 5. Every step prints its rows as it goes and has a generous time limit (compile can take 45 s).
set -u
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1
BASE="--xla_gpu_triton_gemm_any=true"
export XLA_FLAGS="$BASE"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
# the command-buffer lever beside its baseline (same genomes: fitness_median is the fidelity check)
timeout 110 $B --configs four_legged --pops 150 --cpu-pops 150 --out $OUT/lever_baseline.json
XLA_FLAGS="$BASE --xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL" timeout 180 $B --configs four_legged \
    --pops 150 1500 --cpu-pops --out $OUT/lever_cmdbuf.json
timeout 70 $B --configs four_legged --pops 600 --cpu-pops 600 --out $OUT/a600.json
timeout 90 $B --configs wheel --pops 150 4096 --cpu-pops 150 --out $OUT/wheel.json
timeout 60 $B --configs thread --pops 4096 --cpu-pops --out $OUT/thread.json
timeout 90 python3 cost_model.py --modules 8 18 --pops 1500 --backends mjx cpu --out $OUT/cost
