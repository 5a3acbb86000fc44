"""Population evaluation throughput: the GPU backends (mjx: MJX's jax impl; warp: its warp impl)
against the cpu backend, same host.

Times one episode of ``--seconds`` for each configuration and population; physics
steps/s = population x control steps x substeps / wall time; seconds per generation of
15 s episodes are the measured time scaled by 15 / seconds (said so in the output).
Compile time (lower + compile) is reported apart from the steady state (best of
``--repeats`` runs). Writes one JSON with the host, card and versions. With ``--set`` (a speed
lever), it also prints the fidelity of the lever: fixed sets of evolved genomes (``--fidelity``, by
default the committed gaits of (a), thread and wheel, 8 each) evaluated under the reference settings
and under the lever, on the backend timed, 15 s episodes; a lever that moves fitness or speed by more
than 5% is not a default. A set whose own spread (its genomes with their initial CPG states moved by
one part in a million) exceeds 5% is chaotic: judged on validity alone (``fidelity.own_spread``).

  mtran bench --configs four_legged --pops 150 1500 --out bench.json
  mtran bench --backends warp mjx --pops 150 1500 8192 --cpu-pops 150 1500
  mtran bench --pops 4096 --set physics.collision=box

(``python benchmarks/throughput.py`` in a checkout is the same.)
"""

from __future__ import annotations

import os
import platform
import sys
import time
from importlib import resources

import jax
import mujoco
import numpy as np

from .. import _env, settings
from ..errors import MtranError
from ..jsonfile import json_text
from ..model import episode, genome
from ..robot import mjcf, morphology
from ..run import runner
from ..sim import backend, memory
from ..sim import cpu as cpu_backend
from . import fidelity
from .parser import Parser, at_least, output_file

# the default gaits a lever must keep: the committed evolved gaits of (a), the thread and the wheel, 8 each
GAITS = [str(resources.files("mtran_jax").joinpath("gaits", f"{c}.json")) for c in ("four_legged", "thread", "wheel")]


def host_info() -> dict:
    cpu = platform.processor()
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    dev = jax.devices()[0]
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "device": dev.device_kind,
        "platform": dev.platform,
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "python": sys.version.split()[0],
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "deterministic": _env.deterministic(),
        "warp": _warp_version(),
    }


def _warp_version() -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("warp-lang")
    except PackageNotFoundError:
        return None


def peak_memory() -> float | None:
    stats = jax.devices()[0].memory_stats() or {}
    b = stats.get("peak_bytes_in_use")
    return None if b is None else b / 2**20


def setup(config: str, cfg):
    morph = morphology.load(config)
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    return morph, mjm, episode.make_episode(mjm, morph, cfg)


def time_mjx(mjm, ep, pop, repeats: int, devices: int = 0, impl: str = "mjx", cfg=None) -> dict:
    """An mjx-family backend (``impl``: mjx or warp): compile (lower + compile, the start state and Warp's
    kernel loads included) apart from the best of ``repeats`` steady runs."""
    sizes = runner.pool_sizes(impl, mjm, cfg) if cfg else None
    ev = backend.make(impl, mjm, ep, backend.local_devices(devices, "--devices"), sizes)
    t0 = time.perf_counter()
    compiled = ev.evaluate_with_overflow.lower(pop).compile()
    compiled(pop)  # warp loads its kernels on first use: part of the start-up, not the steady state
    compile_s = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        g = jax.tree.map(lambda x: x, pop) if r == 0 else pop
        t0 = time.perf_counter()
        out, overflow = jax.block_until_ready(compiled(g))
        times.append(time.perf_counter() - t0)
    return {
        "compile_s": compile_s,
        "overflow": int(overflow),
        "run_s": min(times),
        "runs_s": times,
        "valid": int(np.sum(out.valid)),
        "fitness_median": float(np.median(out.fitness)),
    }


def time_cpu(mjm, ep, pop, nthread: int, repeats: int = 2) -> dict:
    """The CPU backend after a warm-up through its real code path; best of ``repeats``."""
    ev = cpu_backend.CpuBackend(mjm, ep, nthread)
    t0 = time.perf_counter()
    ev.warmup(pop)  # compiles the per-step JAX functions at this batch shape
    warm = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = ev.evaluate(pop)
        times.append(time.perf_counter() - t0)
    ev.close()
    return {"warmup_s": warm, "run_s": min(times), "runs_s": times, "nthread": nthread, "valid": int(np.sum(out.valid))}


def run_settings(population: int, generations: int, seconds: float):
    """Every generation asked for is run (no stop criterion)."""
    return settings.override(
        settings.defaults(),
        {
            "ga.population": population,
            "ga.generations": generations,
            "episode.seconds": seconds,
            "ga.stop_tolerance": 0.0,
        },
    )


def _parser() -> Parser:
    ap = Parser(prog="mtran bench", description=__doc__.splitlines()[0])
    ap.add_argument("--configs", nargs="+", default=["four_legged"])
    ap.add_argument("--pops", nargs="+", type=at_least(1), default=[150, 1500])
    ap.add_argument(
        "--cpu-pops",
        nargs="*",
        type=at_least(1),
        default=None,
        help="populations for the CPU backend (default: --pops; the option with no values: none)",
    )
    ap.add_argument("--seconds", type=float, default=1.5, help="episode length timed")
    ap.add_argument("--repeats", type=at_least(1), default=2)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument(
        "--backends", nargs="+", choices=["mjx", "warp"], default=None, help="GPU-family backends timed on --pops (mjx)"
    )
    ap.add_argument("--no-mjx", action="store_true", help="time the cpu backend alone")
    ap.add_argument("--single-thread", action="store_true", help="also time the CPU backend on one thread")
    ap.add_argument("--cache-dir", default=None, help="JAX persistent compilation cache (time a 2nd run from it)")
    ap.add_argument(
        "--devices",
        nargs="+",
        type=at_least(0),
        default=[0],
        help="local devices MJX shards over, one row each (0: all)",
    )
    ap.add_argument(
        "--fidelity",
        nargs="+",
        default=GAITS,
        help="genomes.json or best.json files whose gaits a --set lever must keep (default: the committed (a), "
        "thread and wheel gaits; 'none': skip)",
    )
    ap.add_argument("--fidelity-seconds", type=float, default=15.0)
    ap.add_argument("--out", default=None)
    return ap


def _gpu_rows(args, mjm, ep, pop, cfg, n: int, steps_per: int) -> dict:
    """The GPU-family backends at population ``n``, one entry per backend and device count."""
    row = {}
    for impl in [] if args.no_mjx or n not in args.pops else args.backends:
        for ndev in args.devices:
            try:
                r = time_mjx(mjm, ep, pop, args.repeats, ndev, impl, cfg)
            except Exception as e:  # out of memory at large batches: report where it stops
                r = {"error": f"{type(e).__name__}: {str(e).splitlines()[0][:200]}"}
            if "run_s" in r:
                r["steps_per_s"] = n * steps_per / r["run_s"]
                r["s_per_generation_15s"] = r["run_s"] * 15.0 / args.seconds
                r["peak_mib"] = peak_memory()
            r["devices"] = ndev or jax.local_device_count()
            row[impl if ndev == args.devices[0] else f"{impl}_{r['devices']}dev"] = r
    return row


def _cpu_rows(args, mjm, ep, pop, n: int, steps_per: int) -> dict:
    row = {}
    if n in (args.cpu_pops if args.cpu_pops is not None else args.pops):
        r = time_cpu(mjm, ep, pop, os.cpu_count(), args.repeats)
        r["steps_per_s"] = n * steps_per / r["run_s"]
        r["s_per_generation_15s"] = r["run_s"] * 15.0 / args.seconds
        row["cpu"] = r
        if args.single_thread:
            r1 = time_cpu(mjm, ep, pop, 1, args.repeats)
            r1["steps_per_s"] = n * steps_per / r1["run_s"]
            row["cpu_1thread"] = r1
    return row


def _populations(args, cfg) -> list[int]:
    """The populations to time; the largest the cpu backend times is checked against the host's memory
    before any timing (the estimate of its arrays that evolve uses)."""
    cpu = args.cpu_pops if args.cpu_pops is not None else args.pops
    for config in args.configs if cpu else []:
        num = morphology.load(config).num
        memory.check_batch(num, cfg, max(cpu), f"population {max(cpu)} ({config})", "time fewer")
    return sorted(set(args.pops) | set(args.cpu_pops or []))


def _check(args) -> None:
    """Options that contradict each other or the host, before anything is timed."""
    if args.no_mjx and args.backends:
        raise MtranError("--no-mjx times the cpu backend alone: drop --backends, or --no-mjx")
    if args.no_mjx and args.cpu_pops == [] and not args.set:
        raise MtranError("nothing to do: --no-mjx with an empty --cpu-pops times nothing, and no --set lever to judge")
    if not args.no_mjx and max(args.devices) > jax.local_device_count():  # the row would name devices it lacked
        raise MtranError(f"--devices {max(args.devices)}: this host has {jax.local_device_count()} local device(s)")


def main(argv=None) -> dict:
    args = _parser().parse_args(argv)
    _check(args)
    args.backends = args.backends or ["mjx"]
    if args.cache_dir:
        jax.config.update("jax_compilation_cache_dir", args.cache_dir)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    cfg = settings.override(settings.defaults(), [f"episode.seconds={args.seconds}", *args.set])
    check = args.set and args.fidelity != ["none"]
    gaits = [fidelity.load_genomes(p) for p in args.fidelity] if check else []  # a bad file fails before the timing
    result = {
        "host": host_info(),
        "seconds_timed": args.seconds,
        "settings": args.set,
        "rows": [],
        "compilation_cache": args.cache_dir,
    }

    def save():
        if args.out:
            with open(output_file(args.out), "w") as f:
                f.write(json_text(result, indent=1))

    save()  # an --out that cannot be written fails now, not after the timing
    pops = _populations(args, cfg)
    for config in args.configs:
        morph, mjm, ep = setup(config, cfg)
        steps_per = ep.n_ctrl * ep.n_sub
        for n in pops:
            pop = genome.population(jax.random.key(n), n, morph.num, cfg)
            row = {"config": config, "modules": len(morph.modules), "population": n}
            row |= _gpu_rows(args, mjm, ep, pop, cfg, n, steps_per) | _cpu_rows(args, mjm, ep, pop, n, steps_per)
            for impl in args.backends:
                if impl in row and "cpu" in row and "steps_per_s" in row[impl]:
                    row[f"{impl}_over_cpu"] = row[impl]["steps_per_s"] / row["cpu"]["steps_per_s"]
            result["rows"].append(row)
            print(json_text(row), flush=True)
            save()
    if gaits:
        backend = "cpu" if args.no_mjx else args.backends[0]
        result["fidelity"] = {"keeps": None, "gaits": []}  # "keeps" is set once every gait set is judged
        for p, g in zip(args.fidelity, gaits, strict=True):
            result["fidelity"]["gaits"].append(lever_fidelity(p, g, args.set, args.fidelity_seconds, backend))
            save()  # a run cut by a time limit keeps the gait sets it judged
        result["fidelity"]["keeps"] = keeps = verdict(result["fidelity"]["gaits"])
        said = {
            True: "keeps every gait set (a chaotic one: its validity)",
            False: "not a default",
            None: "every set chaotic",
        }
        print(f"{' '.join(args.set)}: {said[keeps]}")
        save()
    return result


def verdict(judged: list[dict]) -> bool | None:
    """A lever keeps the gaits when every set that is not chaotic keeps; None when every set is."""
    said = [d["keeps"] for d in judged if d["keeps"] is not None]
    return all(said) if said else None


def lever_fidelity(path: str, gaits, pairs: list[str], seconds: float, backend: str) -> dict:
    """The gaits of ``path`` (loaded: ``gaits``) under their own settings and under the lever ``pairs``."""
    morph, doc, g = gaits
    ref_cfg = settings.override(settings.load(saved=doc.get("settings")), {"episode.seconds": seconds})
    ref, jitter = fidelity.evaluate_sets(morph, ref_cfg, [g, fidelity.jittered(g)], backend)
    spread = fidelity.own_spread(ref, jitter)
    new = fidelity.evaluate(morph, settings.override(ref_cfg, pairs), g, backend)
    doc = {"genomes": path, "configuration": morph.name, "seconds": seconds, "backend": backend}
    doc |= {"reference": ref, "lever": new, **fidelity.compare(ref, new, spread)}
    ref_f, ref_s = float(np.median(ref["fitness"])), 100 * float(np.median(ref["speed"]))
    print(
        f"fidelity of {' '.join(pairs)} on {len(ref['fitness'])} {morph.name} gaits ({seconds:g} s, {backend}): "
        f"median fitness {ref_f:.1f} -> {doc['median_fitness']:.1f} (per-genome change "
        f"{100 * doc['median_rel_fitness_change']:.1f}%), speed {ref_s:.2f} -> {doc['median_speed_cm_s']:.2f} cm/s "
        f"({100 * doc['median_rel_speed_change']:.1f}%), valid {doc['valid']}/{len(ref['valid'])}: "
        + {
            True: "keeps the gaits",
            False: f"moves them by more than {100 * fidelity.RULE:g}% or makes a gait invalid: not a default",
            None: f"chaotic (own spread {100 * spread['fitness']:.1f}% / {100 * spread['speed']:.1f}%): validity kept",
        }[doc["keeps"]],
        flush=True,
    )
    return doc
