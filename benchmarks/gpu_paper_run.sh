#!/usr/bin/env bash
# Device call: the paper-scale evolution of (a) on the GPU (Table I: 150 x 150, 15 s episodes).
# Usage: bash benchmarks/gpu_paper_run.sh SECONDS [--resume]   (the run folder comes back as a tarball)
set -u
# the run began before GPU runs were made deterministic by default: it goes on in the mode it began in
export XLA_FLAGS="--xla_gpu_triton_gemm_any=true" PYTHONUNBUFFERED=1 MTRAN_DETERMINISTIC=0
limit=${1:-540}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
if [ "${2:-}" = "--resume" ]; then
  mkdir -p /tmp && tar xzf benchmarks/results/paper_a.tgz -C /tmp
  timeout $limit python3 -m mtran_jax.cli evolve --resume /tmp/paper_a --quiet > $OUT/evolve.log 2>&1
else
  timeout $limit python3 -m mtran_jax.cli evolve four_legged --paper --backend mjx --out /tmp/paper_a --quiet > $OUT/evolve.log 2>&1
fi
echo "rc=$?" >> $OUT/evolve.log
tar czf $OUT/paper_a.tgz -C /tmp paper_a
tail -3 /tmp/paper_a/metrics.jsonl
