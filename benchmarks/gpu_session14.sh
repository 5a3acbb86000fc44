#!/usr/bin/env bash
# Device call after gpu_session13.sh (the whole host; DEADLINE seconds, default 580), without the
# deterministic flag. 1) The 7.5 ms timestep (2 physics steps per 15 ms control step instead of 3) for (a)
# at 1,500 beside the default in the same call: time per generation (it keeps (a) and thread on MuJoCo C,
# fails the wheel: results/fidelity_cpu/timestep_7_5ms.json). 2) The wheel at 4,096.
# Usage: bash benchmarks/gpu_session14.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true" MTRAN_DETERMINISTIC=0
start=$SECONDS
deadline=${1:-580}  # seconds this call may run
source "$(dirname "$0")/device_lib.sh"
host_txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
step default1500 $(cap 130) $B --configs four_legged --pops 1500 --cpu-pops 1500 --out $OUT/default1500.json
step dt75 $(cap 150) $B --configs four_legged --pops 1500 --cpu-pops 1500 --set physics.timestep=0.0075 \
  --fidelity none --out $OUT/dt75.json
step wheel4096 $(cap 220) $B --configs wheel --pops 4096 --out $OUT/wheel4096.json
cd ..
cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"
