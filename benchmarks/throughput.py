"""``mtran bench`` from a checkout: population evaluation throughput of the backends on this host
(the code is ``mtran_jax/cli/bench.py``; its options: ``python benchmarks/throughput.py --help``)."""

from mtran_jax.cli import script
from mtran_jax.cli.bench import host_info, main, peak_memory, setup, time_cpu, time_mjx  # noqa: F401

if __name__ == "__main__":
    script(main)
