#!/usr/bin/env bash
# Next device call (about 9 min): GPU determinism across processes and through a resume, what the
# deterministic flag costs at larger populations (and the cheaper flag), the GPU cost model.
set -u
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > $OUT/gpu.txt
t0=$SECONDS
E="python3 -m mtran_jax.cli evolve four_legged --population 150 --seconds 1.5 --backend mjx --quiet"
timeout 120 $E --generations 4 --out /tmp/r1 && timeout 100 $E --generations 4 --out /tmp/r2 \
  && timeout 100 $E --generations 2 --out /tmp/r3 && timeout 100 python3 -m mtran_jax.cli evolve --resume /tmp/r3 \
  --generations 4 --quiet
python3 - <<'PY' | tee $OUT/repeat.txt
import json
rows = {r: [{k: v for k, v in json.loads(l).items() if k != "seconds"} for l in open(f"/tmp/{r}/metrics.jsonl")] for r in ("r1", "r2", "r3")}
print(json.dumps({"second process equals first": rows["r2"] == rows["r1"], "resumed equals uninterrupted": rows["r3"] == rows["r1"]}))
PY
echo "repeat: $((SECONDS - t0)) s"
cd benchmarks
B="python3 throughput.py --seconds 1.5 --repeats 3 --configs four_legged --cpu-pops"
t0=$SECONDS; MTRAN_DETERMINISTIC=0 timeout 130 $B --pops 750 1500 --out $OUT/fast.json; echo "fast: $((SECONDS - t0)) s"
t0=$SECONDS; timeout 130 $B --pops 750 1500 --out $OUT/deterministic.json; echo "deterministic: $((SECONDS - t0)) s"
t0=$SECONDS; MTRAN_DETERMINISTIC=0 XLA_FLAGS="$XLA_FLAGS --xla_gpu_exclude_nondeterministic_ops=true" timeout 130 $B \
  --pops 150 1500 --out $OUT/exclude.json; echo "exclude: $((SECONDS - t0)) s"
