#!/usr/bin/env bash
# Next device call (about 9 min): what the calls of 2026-12-12 left unmeasured for issue 5.
# Every step prints its rows as it goes and has a generous time limit (compile can take 45 s).
set -u
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1
BASE="--xla_gpu_triton_gemm_any=true"
export XLA_FLAGS="$BASE"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
# the command-buffer lever beside its baseline, same process start-up cost
timeout 120 $B --configs four_legged --pops 150 --cpu-pops --out $OUT/lever_baseline.json
XLA_FLAGS="$BASE --xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL" timeout 240 $B --configs four_legged \
    --pops 150 --cpu-pops --out $OUT/lever_cmdbuf.json
timeout 200 $B --configs thread wheel --pops 150 4096 --cpu-pops 150 --out $OUT/others2.json
timeout 150 python3 cost_model.py --modules 8 18 --pops 1500 --backends mjx cpu --out $OUT/cost
