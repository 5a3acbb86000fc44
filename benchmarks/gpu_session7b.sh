#!/usr/bin/env bash
# Device call 2 of session 4 (about 9 min), after call 1 lost its GPU steps: the host-CPU Fig. 8 run
# (cpu backend) had initialised JAX's GPU client and taken 75% of the card's memory. It now runs with
# JAX_PLATFORMS=cpu. GPU (cores 0-3): the paper run of (a) resumed from generation 93, then the GPU
# cost model at 8 and 18 modules. Host CPU (cores 4-15): Fig. 8 at paper scale for (a), continued.
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/paper.log
mkdir -p /tmp/fig8 && tar xzf experiments/results/fig8_paper_calibrated/runs.tgz -C /tmp/fig8
JAX_PLATFORMS=cpu taskset -c 4-15 python3 experiments/fig8_tables.py --settings calibrated --seeds 0-4 \
  --out /tmp/fig8/runs --time-limit 490 --backend cpu --configs four_legged > $OUT/fig8_cpu.log 2>&1 &
tar xzf benchmarks/results/paper_a.tgz -C /tmp
t0=$SECONDS
MTRAN_DETERMINISTIC=0 taskset -c 0-3 timeout 345 python3 -m mtran_jax.cli evolve --resume /tmp/paper_a \
  --time-limit 330 --quiet >> $OUT/paper.log 2>&1
echo "rc=$? wall=$((SECONDS - t0)) s" >> $OUT/paper.log
tar czf $OUT/paper_a.tgz -C /tmp paper_a
t0=$SECONDS
(cd benchmarks && taskset -c 0-3 timeout 165 python3 cost_model.py --modules 8 18 --pops 1500 --backends mjx \
  --out $OUT/cost_model_gpu > $OUT/cost_model.log 2>&1)
echo "cost model rc=$? wall=$((SECONDS - t0)) s" >> $OUT/cost_model.log
wait
tar czf $OUT/runs.tgz -C /tmp/fig8 runs
tail -1 $OUT/fig8_cpu.log; tail -2 $OUT/paper.log; tail -3 $OUT/cost_model.log
