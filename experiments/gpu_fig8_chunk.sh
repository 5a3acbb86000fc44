#!/usr/bin/env bash
# Device call: one chunk of Fig. 8 / Tables II and IV at paper scale (Table I: population 150,
# 150 generations, 15 s episodes; 5 seeds per configuration in one batch; the calibrated motor) on the
# device host's CPU cores. (c) six_legged goes on with the cpu backend it began on (session 5; (a), (b),
# (d), (e), (f) are done); it stops, checkpointed, before SECONDS, and its run folder comes back as a
# tarball (merge it into experiments/results/fig8_paper_calibrated/runs.tgz; the next call continues
# from that). A run goes on with the backend it began on (a resume on another is refused); the GPU is
# free for other work meanwhile (benchmarks/gpu_session9.sh pairs the two).
# Usage: bash experiments/gpu_fig8_chunk.sh SECONDS
set -u
export PYTHONUNBUFFERED=1
limit=${1:-540}
mkdir -p /tmp/fig8 && tar xzf experiments/results/fig8_paper_calibrated/runs.tgz -C /tmp/fig8
python3 experiments/fig8_tables.py --settings calibrated --seeds 0-4 --out /tmp/fig8/runs --time-limit $limit \
  --backend cpu --configs six_legged > $OUT/fig8_cpu.log 2>&1
tar czf $OUT/six_legged.tgz -C /tmp/fig8 runs/six_legged
tail -1 $OUT/fig8_cpu.log; wc -l /tmp/fig8/runs/six_legged/seed_0/metrics.jsonl
