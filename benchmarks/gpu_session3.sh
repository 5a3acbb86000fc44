#!/usr/bin/env bash
# One device call (about 9 min): ten seeds in one batch against one run, the command-buffer lever,
# the two-module / thread / wheel sweeps, and the GPU cost model over chain length.
set -u
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1
BASE="--xla_gpu_triton_gemm_any=true"
export XLA_FLAGS="$BASE"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
cd benchmarks
timeout 150 python3 seeds_batch.py --config four_legged --seeds 10 --generations 3 --backend mjx --out $OUT/seeds_batch.json
timeout 60 python3 throughput.py --configs four_legged --pops 150 --cpu-pops --seconds 1.5 --repeats 3 \
    --out $OUT/lever_baseline.json
XLA_FLAGS="$BASE --xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL" timeout 90 python3 throughput.py \
    --configs four_legged --pops 150 --cpu-pops --seconds 1.5 --repeats 3 --out $OUT/lever_cmdbuf.json
timeout 170 python3 throughput.py --configs two_module thread wheel --pops 150 4096 --cpu-pops 150 --seconds 1.5 \
    --repeats 3 --out $OUT/others.json
timeout 110 python3 cost_model.py --modules 2 8 18 --pops 1500 --backends mjx cpu --out $OUT/cost
