#!/usr/bin/env bash
# Next device call (the whole host; DEADLINE seconds, default 580): what gpu_session12.sh's limits cut.
# 1) The deterministic flag's cost for (a) at 4,096 (against session 7's fast4096.json, 745,849 steps/s;
# the default at 4,096 is measured again here without the flag). 2) The CG solver's speed at 4,096.
# 3) The wheel at 4,096. Each step gets 190 s (start-up, compile, 4 episodes). 1.5 s episodes, best of 3.
# Usage: bash benchmarks/gpu_session13.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
start=$SECONDS
deadline=${1:-580}  # seconds this call may run
source "$(dirname "$0")/device_lib.sh"
host_txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3 --pops 4096"
step deterministic4096 $(cap 190) $B --configs four_legged --out $OUT/deterministic4096.json
MTRAN_DETERMINISTIC=0 step cg $(cap 190) $B --configs four_legged --set physics.solver=cg --fidelity none --out $OUT/cg.json
MTRAN_DETERMINISTIC=0 step wheel4096 $(cap 190) $B --configs wheel --out $OUT/wheel4096.json
cd ..
cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"
