#!/usr/bin/env bash
# Device call after gpu_session11.sh (the whole host; DEADLINE seconds, default 560). 1) What the
# deterministic flag costs for (a) at 4,096 (evaluation only, MJX alone: `--cpu-pops` with no values times no CPU; fast4096.json
# against deterministic4096.json). 2) The CG solver's speed at 4,096 beside fast4096 (its fidelity fails on
# MuJoCo C: results/fidelity_cpu/solver_cg.json). 3) The GPU cost model at 18 modules against the CPU backend at 1,500,
# with the time left (its compile took longer than 165 s in session 4). Each step writes its JSON as it goes.
# Usage: bash benchmarks/gpu_session12.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
start=$SECONDS
deadline=${1:-560}  # seconds this call may run
source "$(dirname "$0")/device_lib.sh"
host_txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3 --configs four_legged"
MTRAN_DETERMINISTIC=0 step fast4096 $(cap 110) $B --pops 4096 --cpu-pops --out $OUT/fast4096.json
step deterministic4096 $(cap 90) $B --pops 4096 --out $OUT/deterministic4096.json
MTRAN_DETERMINISTIC=0 step cg $(cap 90) $B --pops 4096 --set physics.solver=cg --fidelity none --out $OUT/cg.json
MTRAN_DETERMINISTIC=0 step cost18 $(cap 600) python3 cost_model.py --modules 18 --pops 1500 --backends cpu mjx \
  --out $OUT/cost_model
cd ..
cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"
