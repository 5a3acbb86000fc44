#!/usr/bin/env bash
# Device call of 2026-12-12, session 3, second call (about 7.5 min): is an evaluation repeatable on
# the GPU; the paper-scale run of (a) resumed from its generation-93 checkpoint to 150; then, with the
# time left, population 600.
set -u
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
D="python3 benchmarks/determinism.py --config four_legged --population 150 --seconds 1.5"
J="JAX_COMPILATION_CACHE_DIR=/tmp/jc JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0"
t0=$SECONDS
timeout 80 env $J $D --out $OUT/determinism.json
timeout 40 env $J $D   # a second process, same program from the cache: compare the digest
XLA_FLAGS="$XLA_FLAGS --xla_gpu_deterministic_ops=true" timeout 80 $D
echo "determinism: $((SECONDS - t0)) s"
t0=$SECONDS
bash benchmarks/gpu_paper_run.sh $((440 - SECONDS)) --resume; echo "paper run resumed: $((SECONDS - t0)) s"
if [ $SECONDS -lt 380 ]; then
t0=$SECONDS
(cd benchmarks && timeout $((455 - SECONDS)) python3 throughput.py --seconds 1.5 --repeats 3 --configs wheel thread four_legged \
    --pops 600 --cpu-pops 600 --out $OUT/pop600.json)
echo "pop 600: $((SECONDS - t0)) s"
fi
