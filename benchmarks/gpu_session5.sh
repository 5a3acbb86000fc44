#!/usr/bin/env bash
# Device call of 2026-12-12, session 3, second call (about 9 min): the paper-scale run of (a) resumed
# from its generation-93 checkpoint to 150, then the rows the first call's tight limits lost.
set -u
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
t0=$SECONDS
bash benchmarks/gpu_paper_run.sh 330 --resume; echo "paper run resumed: $((SECONDS - t0)) s"
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3"
t0=$SECONDS; timeout 100 $B --configs four_legged --pops 600 --cpu-pops 600 --out $OUT/a600.json; echo "a600: $((SECONDS - t0)) s"
t0=$SECONDS; timeout 110 $B --configs wheel --pops 150 4096 --cpu-pops 150 --out $OUT/wheel.json; echo "wheel: $((SECONDS - t0)) s"
t0=$SECONDS; timeout 70 $B --configs thread --pops 4096 --cpu-pops --out $OUT/thread.json; echo "thread: $((SECONDS - t0)) s"
