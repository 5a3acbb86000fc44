# Sourced by the device scripts (bash): the host record, a step's time limit inside the call's, and a
# timed step that logs its exit code. Needs $OUT, start and deadline set by the caller.
host_txt() {
  { nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; lscpu | grep "Model name"; nproc
    python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__)"; } > $OUT/host.txt
}
cap() { local l=$((deadline - (SECONDS - start))); echo $(( $1 < l ? $1 : l )); }  # min(limit, time left)
step() { local name=$1 t0=$SECONDS; shift; timeout "$@" >> $OUT/bench.log 2>&1; echo "$name: rc=$? $((SECONDS - t0)) s" >> $OUT/steps.txt; }
