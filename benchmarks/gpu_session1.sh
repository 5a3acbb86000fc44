#!/usr/bin/env bash
# One device call: MJX on the GPU against the CPU backend on the same host, and the cost model.
# (The first call of 2026-12-12 ran an older throughput.py whose CPU timings included compilation.)
set -u
export XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
B="python3 benchmarks/throughput.py --seconds 1.5 --repeats 2"
$B --configs four_legged --pops 150 1500 8192 --cpu-pops 150 1500 --single-thread --cache-dir /tmp/jc --out $OUT/four_legged.json
$B --configs four_legged --pops 150 --cpu-pops --cache-dir /tmp/jc --out $OUT/cache_warm.json
$B --configs two_module thread wheel --pops 150 4096 --cpu-pops 150 --out $OUT/others.json
(cd benchmarks && python3 cost_model.py --modules 2 8 18 --pops 1500 --backends mjx cpu --out $OUT/cost)
