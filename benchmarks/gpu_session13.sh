#!/usr/bin/env bash
# Next device call (the whole host; DEADLINE seconds, default 580): what gpu_session12.sh's limits cut, for
# (a) at 4,096, each against the default without the flag measured first in the same call. 1) the default
# without the deterministic flag (session 7: 745,849 steps/s); 2) with it (its cost at 4,096); 3) the CG
# solver. gpu_session14.sh follows. 1.5 s episodes, best of 3; each step writes its JSON under $OUT.
# Usage: bash benchmarks/gpu_session13.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
start=$SECONDS
deadline=${1:-580}  # seconds this call may run
source "$(dirname "$0")/device_lib.sh"
host_txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3 --pops 4096 --configs four_legged"
MTRAN_DETERMINISTIC=0 step fast4096 $(cap 130) $B --out $OUT/fast4096.json
step deterministic4096 $(cap 220) $B --out $OUT/deterministic4096.json
MTRAN_DETERMINISTIC=0 step cg $(cap 220) $B --set physics.solver=cg --fidelity none --out $OUT/cg.json
cd ..
cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"
