#!/usr/bin/env bash
# Device call (the whole host; DEADLINE seconds, default 540), after gpu_session9.sh whose sweeps were cut
# (its evolve steps took 306 s). 1) The wheel at 150 and 1,500 against the CPU backend. 2) What the
# deterministic flag costs for (a) at 1,500 (evaluation only; fast.json against deterministic.json).
# 3) The root lever's speed: thread at 150 and 1,500 with physics.root=centre beside the default tree at 150
# (the default at 1,500 is in gpu_session9's thread.json). Without the deterministic flag except in 2).
# 1.5 s episodes, best of 3; each step writes its JSON under $OUT as it goes.
# Usage: bash benchmarks/gpu_session10.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
start=$SECONDS
deadline=${1:-540}  # seconds this call may run
source "$(dirname "$0")/device_lib.sh"
host_txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
MTRAN_DETERMINISTIC=0 step wheel $(cap 140) $B --configs wheel --pops 150 1500 --cpu-pops 150 1500 --out $OUT/wheel.json
MTRAN_DETERMINISTIC=0 step fast $(cap 100) $B --configs four_legged --pops 1500 --cpu-pops --out $OUT/fast.json
step deterministic $(cap 100) $B --configs four_legged --pops 1500 --cpu-pops --out $OUT/deterministic.json
MTRAN_DETERMINISTIC=0 step root_centre $(cap 100) $B --configs thread --pops 150 1500 --cpu-pops --set physics.root=centre \
  --out $OUT/root_centre.json
MTRAN_DETERMINISTIC=0 step root_first $(cap 70) $B --configs thread --pops 150 --cpu-pops --out $OUT/root_first.json
cd ..
cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"
