#!/usr/bin/env bash
# Device call for (a)'s levers (the whole host), each beside the default measured first in the same call:
# 1) the default without the deterministic flag at 1,500 (with the CPU backend) and 4,096; 2) with the flag
# (what the package's default costs); 3) the 7.5 ms timestep at 1,500 with the CPU backend (2 physics steps
# per 15 ms control step instead of 3; keeps (a) and thread on MuJoCo C, fails the wheel:
# results/fidelity_cpu/timestep_7_5ms.json); 4) the CG solver at 1,500 and 4,096 (fails on MuJoCo C:
# results/fidelity_cpu/solver_cg.json). 1.5 s episodes, best of 3.
# Usage: bash benchmarks/gpu_session14.sh [DEADLINE]
set -u
source "$(dirname "$0")/device_lib.sh"
begin "${1:-580}"
B="python3 throughput.py --seconds 1.5 --repeats 3 --configs four_legged"
MTRAN_DETERMINISTIC=0 step default $(cap 160) $B --pops 1500 4096 --cpu-pops 1500 --out $OUT/default.json
step deterministic $(cap 160) $B --pops 1500 4096 --cpu-pops --out $OUT/deterministic.json
MTRAN_DETERMINISTIC=0 step dt75 $(cap 130) $B --pops 1500 --cpu-pops 1500 --set physics.timestep=0.0075 \
  --fidelity none --out $OUT/dt75.json
MTRAN_DETERMINISTIC=0 step cg $(cap 130) $B --pops 1500 4096 --cpu-pops --set physics.solver=cg --fidelity none \
  --out $OUT/cg.json
finish
