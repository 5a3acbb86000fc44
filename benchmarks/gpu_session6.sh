#!/usr/bin/env bash
# A later device call (about 7 min; the whole host): what the deterministic flag costs at larger
# populations, and the cheaper flag. (Repeatability across processes and a resume: gpu_session8.sh.)
set -u
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3 --configs four_legged --cpu-pops"
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout 130 $B --pops 750 1500 --out $OUT/fast.json; echo "fast: $((SECONDS - t0)) s"
t0=$SECONDS; timeout 130 $B --pops 750 1500 --out $OUT/deterministic.json; echo "deterministic: $((SECONDS - t0)) s"
t0=$SECONDS; MTRAN_DETERMINISTIC=0 XLA_FLAGS="$XLA_FLAGS --xla_gpu_exclude_nondeterministic_ops=true" timeout 130 $B \
  --pops 150 1500 --out $OUT/exclude.json; echo "exclude: $((SECONDS - t0)) s"
