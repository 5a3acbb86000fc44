#!/usr/bin/env bash
# Next device call (the whole host; DEADLINE seconds, default 560); gpu_session12.sh follows it. 1) thread and wheel at 4,096 (MJX).
# 2) Two solver iterations on MJX: speed of (a) at 150 and 1,500 and the lever's fidelity on the committed
# (a), thread and wheel gaits, evaluated by MJX on the GPU (on MuJoCo C it keeps (a) and fails the others).
# Without the deterministic flag (like the other speed tables). Each step writes its JSON under $OUT as it goes.
# Usage: bash benchmarks/gpu_session11.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true" MTRAN_DETERMINISTIC=0
start=$SECONDS
deadline=${1:-560}  # seconds this call may run
source "$(dirname "$0")/device_lib.sh"
host_txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
step large $(cap 150) $B --configs thread wheel --pops 4096 --cpu-pops --out $OUT/large.json
step iter2 $(cap 600) $B --configs four_legged --pops 150 1500 --cpu-pops --set physics.iterations=2 \
  --set physics.ls_iterations=4 --out $OUT/iter2.json
cd ..
cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"
