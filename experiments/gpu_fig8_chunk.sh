#!/usr/bin/env bash
# Device call: one chunk of Fig. 8 / Tables II and IV at paper scale (Table I: population 150,
# 150 generations, 15 s episodes; 5 seeds per configuration in one batch; the calibrated motor).
# The GPU evolves (c) six_legged (mjx, deterministic) while 12 of the host's cores go on with (b)
# h_shaped on the cpu backend it began on ((a), (d), (e), (f) are done: sessions 3-4); both stop,
# checkpointed, before SECONDS; the run folders come back as one tarball (commit it as
# experiments/results/fig8_paper_calibrated/runs.tgz; the next call continues from it).
# A run goes on with the backend it began on (a resume on another is refused).
# Usage: bash experiments/gpu_fig8_chunk.sh SECONDS
set -u
export XLA_FLAGS="--xla_gpu_triton_gemm_any=true" PYTHONUNBUFFERED=1
limit=${1:-540}
saved=experiments/results/fig8_paper_calibrated/runs.tgz
mkdir -p /tmp/fig8
[ -f $saved ] && tar xzf $saved -C /tmp/fig8
F="python3 experiments/fig8_tables.py --settings calibrated --seeds 0-4 --out /tmp/fig8/runs --time-limit $limit"
taskset -c 4-15 $F --backend cpu --configs h_shaped > $OUT/fig8_cpu.log 2>&1 &
taskset -c 0-3 $F --backend mjx --configs six_legged > $OUT/fig8_mjx.log 2>&1
wait
tar czf $OUT/runs.tgz -C /tmp/fig8 runs
for f in /tmp/fig8/runs/*/seed_0/metrics.jsonl; do echo "$f: $(wc -l < $f) generations"; done
