#!/usr/bin/env bash
# One device call (about 7 min): configuration (a) on MJX (GPU) against the CPU backend on the same
# host, compile from the persistent cache, and the latency levers at a population of 150.
set -u
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1
BASE="--xla_gpu_triton_gemm_any=true"
export XLA_FLAGS="$BASE"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
B="python3 benchmarks/throughput.py --seconds 1.5 --repeats 3"
timeout 300 $B --configs four_legged --pops 150 1500 8192 --cpu-pops 150 1500 --single-thread \
    --cache-dir /tmp/jc --out $OUT/four_legged.json
timeout 60 $B --configs four_legged --pops 150 --cpu-pops --cache-dir /tmp/jc --out $OUT/cache_warm.json
# levers (same genomes: the fitness median of each row is the fidelity check)
XLA_FLAGS="$BASE --xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL" timeout 60 $B --configs four_legged --pops 150 \
    --cpu-pops --out $OUT/lever_cmdbuf.json
# (physics.unroll=4 compiled 9x slower on the CPU: not tried here)
timeout 150 $B --configs four_legged --pops 150 --cpu-pops --set physics.unroll_substeps=true --out $OUT/lever_unroll_sub.json
