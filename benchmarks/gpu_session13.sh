#!/usr/bin/env bash
# Device call for the sweep's empty cells (benchmarks/results/h100_session7/throughput.md; the whole host),
# without the deterministic flag, each MJX point with its CPU backend point in the same call: the wheel at
# 4,096, 8,192 and 16,384 (CPU at 4,096); thread at 8,192 and 16,384 (CPU at 4,096); two_module at 600, 1,500,
# 8,192 and 16,384 (CPU at 600, 1,500 and 4,096); the CPU backend for (a) at 4,096. 1.5 s episodes, best of 3;
# each step writes its JSON under $OUT row by row. gpu_session14.sh follows.
# Usage: bash benchmarks/gpu_session13.sh [DEADLINE]
set -u
source "$(dirname "$0")/device_lib.sh"
begin "${1:-580}"
export MTRAN_DETERMINISTIC=0
B="python3 throughput.py --seconds 1.5 --repeats 3"
step wheel $(cap 220) $B --configs wheel --pops 4096 8192 16384 --cpu-pops 4096 --out $OUT/wheel.json
step thread $(cap 170) $B --configs thread --pops 8192 16384 --cpu-pops 4096 --out $OUT/thread.json
step two $(cap 170) $B --configs two_module --pops 600 1500 8192 16384 --cpu-pops 600 1500 4096 --out $OUT/two.json
step cpu4096 $(cap 60) $B --no-mjx --configs four_legged --pops 4096 --out $OUT/cpu4096.json
finish
