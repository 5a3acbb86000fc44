#!/usr/bin/env bash
# One device call: throughput sweep of MJX on the GPU against the CPU backend on the same host.
set -u
export XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
B="python3 benchmarks/throughput.py --seconds 1.5 --repeats 2"
$B --configs four_legged --pops 150 1500 4096 16384 --cpu-pops 150 1500 --single-thread --out $OUT/four_legged.json
$B --configs four_legged --pops 4096 --cpu-pops --set physics.iterations=1 --set physics.ls_iterations=4 --out $OUT/lever_iter1.json
$B --configs four_legged --pops 4096 --cpu-pops --set physics.collision=box --out $OUT/lever_box.json
$B --configs two_module thread wheel --pops 150 4096 --cpu-pops 150 --out $OUT/others.json
