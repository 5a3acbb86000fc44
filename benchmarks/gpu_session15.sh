#!/usr/bin/env bash
# Record of session 8's third device call (an H200, on the machine of gpu_session13.sh and gpu_session14.sh,
# 264 s; it ran as this one line): (a) at 150, 8,192 and 16,384 and thread at 150, 1,500 and 4,096, with the
# CPU backend at 150 (and 1,500 for thread), without the deterministic flag, so that the sweep of that card
# has its own points where the H100's sweep had them. 1.5 s episodes, best of 3.
# Usage: bash benchmarks/gpu_session15.sh [DEADLINE]
set -u
source "$(dirname "$0")/device_lib.sh"
begin "${1:-320}"
export MTRAN_DETERMINISTIC=0
B="python3 throughput.py --seconds 1.5 --repeats 3"
step a $(cap 200) $B --configs four_legged --pops 150 8192 16384 --cpu-pops 150 --out $OUT/four_legged.json
step thread $(cap 200) $B --configs thread --pops 150 1500 4096 --cpu-pops 150 1500 --out $OUT/thread.json
finish
