# Sourced by the device scripts (bash): the call's set-up and end, the host record, a step's time limit
# inside the call's, and a timed step that logs its exit code. Needs $OUT (the device tool's folder).
host_txt() {
  { nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; lscpu | grep "Model name"; nproc
    python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__)"; } > $OUT/host.txt
}
# begin [DEADLINE]: the call's clock and deadline (seconds, default 580), the flags, the host record; cd benchmarks.
begin() {
  export PYTHONUNBUFFERED=1 XLA_FLAGS="--xla_gpu_triton_gemm_any=true"
  start=$SECONDS deadline=${1:-580}
  host_txt
  cd "$(dirname "${BASH_SOURCE[0]}")" || exit
}
finish() { cat $OUT/steps.txt; echo "call: $((SECONDS - start)) s"; }
cap() { local l=$((deadline - (SECONDS - start))); echo $(( $1 < l ? $1 : l )); }  # min(limit, time left)
step() { local name=$1 t0=$SECONDS; shift; timeout "$@" >> $OUT/bench.log 2>&1; echo "$name: rc=$? $((SECONDS - t0)) s" >> $OUT/steps.txt; }
