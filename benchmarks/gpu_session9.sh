#!/usr/bin/env bash
# Device call (about 9.5 min). Host CPU (cores 2-15): Fig. 8 at paper scale for (c) six_legged on the
# cpu backend, continued from the committed runs tarball. GPU (cores 0-1) meanwhile: determinism across
# processes and through a resume (the package default), then what the deterministic flag costs for (a)
# at 750 and 1,500 (evaluation only, 1.5 s episodes, best of 3). Returns six_legged.tgz (merge into
# experiments/results/fig8_paper_calibrated/runs.tgz), repeat.txt, fast.json, deterministic.json.
# Usage: bash benchmarks/gpu_session9.sh [FIG8_SECONDS]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
limit=${1:-500}
start=$SECONDS
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; lscpu | grep "Model name"; nproc; } > $OUT/host.txt
mkdir -p /tmp/fig8 && tar xzf experiments/results/fig8_paper_calibrated/runs.tgz -C /tmp/fig8
taskset -c 2-15 python3 experiments/fig8_tables.py --settings calibrated --seeds 0-4 --out /tmp/fig8/runs \
  --time-limit $limit --backend cpu --configs six_legged > $OUT/fig8_cpu.log 2>&1 &
export JAX_COMPILATION_CACHE_DIR=/tmp/jaxcache  # r2, r3 and the resume load r1's program
E="taskset -c 0-1 python3 -m mtran_jax.cli evolve four_legged --population 150 --seconds 1.5 --backend mjx --quiet"
step() { local t0=$SECONDS; timeout "$@" >> $OUT/repeat.log 2>&1; echo "rc=$? $((SECONDS - t0)) s: ${*:2:12}" >> $OUT/repeat.txt; }
step 150 $E --generations 4 --out /tmp/r1
step 100 $E --generations 4 --out /tmp/r2
step 100 $E --generations 2 --out /tmp/r3
step 100 taskset -c 0-1 python3 -m mtran_jax.cli evolve --resume /tmp/r3 --generations 4 --quiet
python3 - <<'PY' >> $OUT/repeat.txt 2>&1
import json
rows = {r: [{k: v for k, v in json.loads(l).items() if k != "seconds"} for l in open(f"/tmp/{r}/metrics.jsonl")] for r in ("r1", "r2", "r3")}
print(json.dumps({"generations": [len(v) for v in rows.values()], "second process equals first": rows["r2"] == rows["r1"],
                  "resumed equals uninterrupted": rows["r3"] == rows["r1"]}))
PY
unset JAX_COMPILATION_CACHE_DIR
cd benchmarks
B="taskset -c 0-1 python3 throughput.py --seconds 1.5 --repeats 3 --configs four_legged --cpu-pops --pops 750 1500"
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout 130 $B --out $OUT/fast.json > $OUT/flag.log 2>&1; echo "fast: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
t0=$SECONDS; timeout 130 $B --out $OUT/deterministic.json >> $OUT/flag.log 2>&1; echo "deterministic: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
cd ..
wait
tar czf $OUT/six_legged.tgz -C /tmp/fig8 runs/six_legged
tail -1 $OUT/fig8_cpu.log; wc -l /tmp/fig8/runs/six_legged/seed_0/metrics.jsonl; cat $OUT/repeat.txt; echo "call: $((SECONDS - start)) s"
