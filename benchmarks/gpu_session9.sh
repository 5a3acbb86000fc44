#!/usr/bin/env bash
# Device call (about 9 min, the whole host). 1) GPU determinism across processes and through a resume
# (the package default). 2) What the deterministic flag costs for (a) at 1,500 (evaluation only, 1.5 s
# episodes, best of 3). 3) The wheel at 150, 1,500, 4,096 and the thread at 1,500, 4,096 against the CPU
# backend at 150 and 1,500, without the flag like the other tables of RESULTS.md; 4) the thread with its
# tree rooted at its centre (physics.root=centre) at 150 and 1,500. Each step writes its
# results under $OUT as it goes (repeat.txt, fast.json, deterministic.json, wheel.json, thread.json).
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
start=$SECONDS
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; lscpu | grep "Model name"; nproc
  python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__)"; } > $OUT/host.txt
export JAX_COMPILATION_CACHE_DIR=/tmp/jaxcache  # r2, r3 and the resume load r1's program
E="python3 -m mtran_jax.cli evolve four_legged --population 150 --seconds 1.5 --backend mjx --quiet"
step() { local t0=$SECONDS; timeout "$@" >> $OUT/repeat.log 2>&1; echo "rc=$? $((SECONDS - t0)) s: ${*:2:12}" >> $OUT/repeat.txt; }
step 150 $E --generations 4 --out /tmp/r1
step 90 $E --generations 4 --out /tmp/r2
step 90 $E --generations 2 --out /tmp/r3
step 90 python3 -m mtran_jax.cli evolve --resume /tmp/r3 --generations 4 --quiet
python3 - <<'PY' >> $OUT/repeat.txt 2>&1
import json
rows = {r: [{k: v for k, v in json.loads(l).items() if k != "seconds"} for l in open(f"/tmp/{r}/metrics.jsonl")] for r in ("r1", "r2", "r3")}
print(json.dumps({"generations": [len(v) for v in rows.values()], "second process equals first": rows["r2"] == rows["r1"],
                  "resumed equals uninterrupted": rows["r3"] == rows["r1"]}))
PY
unset JAX_COMPILATION_CACHE_DIR
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout 80 $B --configs four_legged --pops 1500 --cpu-pops --out $OUT/fast.json \
  > $OUT/bench.log 2>&1; echo "fast: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
t0=$SECONDS; timeout 80 $B --configs four_legged --pops 1500 --cpu-pops --out $OUT/deterministic.json >> $OUT/bench.log 2>&1
echo "deterministic: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout $((560 - (SECONDS - start) - 200)) $B --configs wheel --pops 150 1500 4096 \
  --cpu-pops 150 1500 --out $OUT/wheel.json >> $OUT/bench.log 2>&1; echo "wheel: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout $((560 - (SECONDS - start) - 80)) $B --configs thread --pops 150 1500 4096 \
  --cpu-pops 1500 --out $OUT/thread.json >> $OUT/bench.log 2>&1; echo "thread: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout $((560 - (SECONDS - start))) $B --configs thread --pops 150 1500 --cpu-pops \
  --set physics.root=centre --out $OUT/thread_centre.json >> $OUT/bench.log 2>&1
echo "thread, root centre: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
cat $OUT/repeat.txt; echo "call: $((SECONDS - start)) s"
