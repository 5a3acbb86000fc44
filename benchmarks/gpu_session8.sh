#!/usr/bin/env bash
# Device call (about 9.5 min). GPU (cores 0-3): the paper-scale run of (a) from generation 131 to
# 150 (its own mode: MTRAN_DETERMINISTIC=0), then GPU determinism across processes and through a
# resume (the package default). Host CPU (cores 4-15) meanwhile: Fig. 8 at paper scale for (c)
# six_legged on the cpu backend (which keeps JAX off the GPU), begun or continued from the committed
# runs tarball. Returns paper_a.tgz (commit as benchmarks/results/paper_a.tgz) and six_legged.tgz
# (its run folder: merge into experiments/results/fig8_paper_calibrated/runs.tgz).
# Usage: bash benchmarks/gpu_session8.sh [FIG8_SECONDS]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
limit=${1:-500}
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; lscpu | grep "Model name"; nproc; } > $OUT/host.txt
mkdir -p /tmp/fig8 && tar xzf experiments/results/fig8_paper_calibrated/runs.tgz -C /tmp/fig8
taskset -c 4-15 python3 experiments/fig8_tables.py --settings calibrated --seeds 0-4 --out /tmp/fig8/runs \
  --time-limit $limit --backend cpu --configs six_legged > $OUT/fig8_cpu.log 2>&1 &
tar xzf benchmarks/results/paper_a.tgz -C /tmp
t0=$SECONDS
MTRAN_DETERMINISTIC=0 taskset -c 0-3 timeout 240 python3 -m mtran_jax.cli evolve --resume /tmp/paper_a --quiet \
  > $OUT/paper.log 2>&1
echo "rc=$? wall=$((SECONDS - t0)) s" >> $OUT/paper.log
tar czf $OUT/paper_a.tgz -C /tmp paper_a
t0=$SECONDS
export JAX_COMPILATION_CACHE_DIR=/tmp/jaxcache  # r2, r3 and the resume load r1's program
E="taskset -c 0-3 python3 -m mtran_jax.cli evolve four_legged --population 150 --seconds 1.5 --backend mjx --quiet"
timeout 80 $E --generations 4 --out /tmp/r1 && timeout 50 $E --generations 4 --out /tmp/r2 \
  && timeout 50 $E --generations 2 --out /tmp/r3 && timeout 50 taskset -c 0-3 python3 -m mtran_jax.cli evolve \
  --resume /tmp/r3 --generations 4 --quiet
python3 benchmarks/same_metrics.py /tmp/r1 /tmp/r2 /tmp/r3 > $OUT/repeat.txt 2>&1  # r2: a second process, r3: resumed
echo "repeat: $((SECONDS - t0)) s" >> $OUT/repeat.txt
wait
tar czf $OUT/six_legged.tgz -C /tmp/fig8 runs/six_legged
tail -2 $OUT/fig8_cpu.log; wc -l /tmp/fig8/runs/six_legged/seed_0/metrics.jsonl; tail -3 $OUT/paper.log; cat $OUT/repeat.txt
