#!/usr/bin/env bash
# Device call (the whole host; DEADLINE seconds, default 560). 1) GPU determinism across processes and
# through a resume (the package default). 2) The wheel at 150 and 1,500 and the thread at 1,500 and 4,096
# against the CPU backend (the wheel at 150 and 1,500, the thread at 1,500), without the deterministic
# flag like the other tables of RESULTS.md. 3) What the flag costs for (a) at 1,500 (evaluation only).
# 1.5 s episodes, best of 3. Each step writes under $OUT as it goes (repeat.txt, wheel.json, thread.json,
# fast.json, deterministic.json).
# Usage: bash benchmarks/gpu_session9.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
start=$SECONDS
deadline=${1:-560}  # seconds this call may run
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; lscpu | grep "Model name"; nproc
  python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__)"; } > $OUT/host.txt
export JAX_COMPILATION_CACHE_DIR=/tmp/jaxcache  # r2, r3 and the resume load r1's program
E="python3 -m mtran_jax.cli evolve four_legged --population 150 --seconds 1.5 --backend mjx --quiet"
step() { local t0=$SECONDS; timeout "$@" >> $OUT/repeat.log 2>&1; echo "rc=$? $((SECONDS - t0)) s: ${*:2:12}" >> $OUT/repeat.txt; }
step 150 $E --generations 4 --out /tmp/r1
step 90 $E --generations 4 --out /tmp/r2
step 90 $E --generations 2 --out /tmp/r3
step 90 python3 -m mtran_jax.cli evolve --resume /tmp/r3 --generations 4 --quiet
python3 benchmarks/same_metrics.py /tmp/r1 /tmp/r2 /tmp/r3 >> $OUT/repeat.txt 2>&1  # r2: a second process, r3: resumed
unset JAX_COMPILATION_CACHE_DIR
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
left() { echo $((deadline - (SECONDS - start) - $1)); }
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout $(left 200) $B --configs wheel --pops 150 1500 --cpu-pops 150 1500 \
  --out $OUT/wheel.json > $OUT/bench.log 2>&1; echo "wheel: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout $(left 110) $B --configs thread --pops 1500 4096 --cpu-pops 1500 \
  --out $OUT/thread.json >> $OUT/bench.log 2>&1; echo "thread: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout $(left 55) $B --configs four_legged --pops 1500 --cpu-pops \
  --out $OUT/fast.json >> $OUT/bench.log 2>&1; echo "fast: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
t0=$SECONDS; timeout $(left 0) $B --configs four_legged --pops 1500 --cpu-pops --out $OUT/deterministic.json \
  >> $OUT/bench.log 2>&1; echo "deterministic: rc=$? $((SECONDS - t0)) s" >> $OUT/repeat.txt
cd ..
cat $OUT/repeat.txt; echo "call: $((SECONDS - start)) s"
