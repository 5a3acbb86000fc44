#!/usr/bin/env bash
# Device call (the whole host; DEADLINE seconds, default 560), after gpu_session9.sh. 1) The root lever's
# speed: thread at 150 and 1,500 with physics.root=centre beside the default tree. 2) The cheaper way to
# determinism: --xla_gpu_exclude_nondeterministic_ops=true, repeatability and speed for (a) at 150.
# 3) The GPU cost model at 18 modules against the CPU backend, 1,500. Without the deterministic flag
# (like the other tables of RESULTS.md) except where said. 1.5 s episodes, best of 3. Each step writes
# under $OUT as it goes (root_default.json, root_centre.json, exclude.json, exclude_repeat.txt,
# cost_model/cost_model.json).
# Usage: bash benchmarks/gpu_session10.sh [DEADLINE]
set -u
export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true" MTRAN_DETERMINISTIC=0
start=$SECONDS
deadline=${1:-560}  # seconds this call may run
left() { echo $((deadline - (SECONDS - start) - $1)); }
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; lscpu | grep "Model name"; nproc
  python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__)"; } > $OUT/host.txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3 --configs thread --pops 150 1500 --cpu-pops"
t0=$SECONDS; timeout 100 $B --out $OUT/root_default.json > $OUT/bench.log 2>&1; echo "root default: rc=$? $((SECONDS - t0)) s" >> $OUT/steps.txt
t0=$SECONDS; timeout 100 $B --set physics.root=centre --out $OUT/root_centre.json >> $OUT/bench.log 2>&1; echo "root centre: rc=$? $((SECONDS - t0)) s" >> $OUT/steps.txt
X="$XLA_FLAGS --xla_gpu_exclude_nondeterministic_ops=true"
for i in 1 2; do  # two processes: the digest must match between them too
  t0=$SECONDS; XLA_FLAGS="$X" timeout 70 python3 determinism.py --config four_legged --population 150 --seconds 1.5 \
    --out $OUT/exclude_$i.json >> $OUT/exclude_repeat.txt 2>&1; echo "exclude $i: rc=$? $((SECONDS - t0)) s" >> $OUT/steps.txt
done
t0=$SECONDS; timeout $(left 5) python3 cost_model.py --modules 18 --pops 1500 --backends cpu mjx --out $OUT/cost_model \
  > $OUT/cost_model.log 2>&1; echo "cost model 18: rc=$? $((SECONDS - t0)) s" >> $OUT/steps.txt
cd ..
cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"
