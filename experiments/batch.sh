#!/usr/bin/env bash
# Batch runs over configurations and seeds from a shell script.
#   bash experiments/batch.sh [GENERATIONS] [POPULATION]
# Each configuration runs its seeds together in one batch (--seeds); a stopped batch
# continues with the same command (it resumes every folder that already holds a run).
set -euo pipefail
gens=${1:-30}
pop=${2:-40}
for config in thread four_legged wheel; do
  out=runs/batch/$config
  if [ -f "$out/config.json" ]; then
    mtran evolve --resume "$out" --generations "$gens" --quiet
  else
    mtran evolve "$config" --seeds 0-2 --population "$pop" --generations "$gens" --out "$out" --quiet
  fi
done
