#!/usr/bin/env bash
# (Its GPU steps failed: this fig8 job, then without JAX_PLATFORMS=cpu, took 75% of the GPU memory; now fixed in the package.)
# Device call 1 of session 4 (about 9.5 min). GPU (cores 0-3): the paper-scale run of (a) resumed from
# its generation-93 checkpoint to the end (the mode it began in: MTRAN_DETERMINISTIC=0), then GPU
# determinism across processes and through a resume (the package default, deterministic ops).
# Host CPU (cores 4-15) meanwhile: Fig. 8 at paper scale for (a) on the cpu backend (time-limited,
# checkpointed; continues from experiments/results/fig8_paper_calibrated/runs.tgz).
# Usage: bash benchmarks/gpu_session7.sh
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
lscpu | grep -m1 "Model name" >> $OUT/gpu.txt
mkdir -p /tmp/fig8 && tar xzf experiments/results/fig8_paper_calibrated/runs.tgz -C /tmp/fig8
taskset -c 4-15 python3 experiments/fig8_tables.py --settings calibrated --seeds 0-4 --out /tmp/fig8/runs \
  --time-limit 520 --backend cpu --configs four_legged > $OUT/fig8_cpu.log 2>&1 &
tar xzf benchmarks/results/paper_a.tgz -C /tmp
t0=$SECONDS
MTRAN_DETERMINISTIC=0 taskset -c 0-3 timeout 330 python3 -m mtran_jax.cli evolve --resume /tmp/paper_a \
  --time-limit 310 --quiet > $OUT/paper.log 2>&1
echo "rc=$? wall=$((SECONDS - t0)) s" >> $OUT/paper.log
tar czf $OUT/paper_a.tgz -C /tmp paper_a
t0=$SECONDS
export JAX_COMPILATION_CACHE_DIR=/tmp/jaxcache  # r2, r3 and the resume load r1's program
E="taskset -c 0-3 python3 -m mtran_jax.cli evolve four_legged --population 150 --seconds 1.5 --backend mjx --quiet"
timeout 70 $E --generations 4 --out /tmp/r1 && timeout 45 $E --generations 4 --out /tmp/r2 \
  && timeout 45 $E --generations 2 --out /tmp/r3 && timeout 45 taskset -c 0-3 python3 -m mtran_jax.cli evolve \
  --resume /tmp/r3 --generations 4 --quiet
python3 - <<'PY' > $OUT/repeat.txt 2>&1
import json
rows = {r: [{k: v for k, v in json.loads(l).items() if k != "seconds"} for l in open(f"/tmp/{r}/metrics.jsonl")] for r in ("r1", "r2", "r3")}
print(json.dumps({"generations": [len(v) for v in rows.values()], "second process equals first": rows["r2"] == rows["r1"],
                  "resumed equals uninterrupted": rows["r3"] == rows["r1"]}))
PY
echo "repeat: $((SECONDS - t0)) s" >> $OUT/repeat.txt
wait
tar czf $OUT/runs.tgz -C /tmp/fig8 runs
tail -2 $OUT/fig8_cpu.log; tail -3 $OUT/paper.log; cat $OUT/repeat.txt
