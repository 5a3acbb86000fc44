#!/usr/bin/env bash
# Device call for the sweep's empty cells (benchmarks/results/h100_session7/throughput.md; the whole host;
# DEADLINE seconds, default 580), without the deterministic flag: two_module at 600, 1,500, 8,192 and
# 16,384 with the CPU backend at 600, 1,500 and 4,096; thread and wheel at 8,192 and 16,384 with the CPU
# backend at 4,096 (wheel on MJX at 4,096: gpu_session14.sh). 1.5 s episodes, best of 3.
# Usage: bash benchmarks/gpu_session15.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true" MTRAN_DETERMINISTIC=0
start=$SECONDS
deadline=${1:-580}  # seconds this call may run
source "$(dirname "$0")/device_lib.sh"
host_txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
step two $(cap 220) $B --configs two_module --pops 600 1500 8192 16384 --cpu-pops 600 1500 4096 --out $OUT/two.json
step big $(cap 600) $B --configs thread wheel --pops 8192 16384 --cpu-pops 4096 --out $OUT/big.json
cd ..
cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"
