"""Scale-out: runs in one batch, islands, the population sharded over (forced) CPU devices."""

import json
import os
import subprocess
import sys

from mtran_jax import evolve, settings

SHARDED = """
import json, sys
from mtran_jax import evolve, settings
import jax
assert jax.device_count() == 4, jax.devices()
cfg = settings.override(settings.defaults(), {"episode.seconds": 0.45, "ga.population": 8, "ga.generations": 2,
                        "ga.stop_tolerance": 0.0})
four = evolve("two_module", sys.argv[1], cfg, backend="mjx", outputs=False)
one = evolve("two_module", None, settings.override(cfg, {"run.devices": 1}), backend="mjx", outputs=False)
print(json.dumps({"four": four.history, "one": one.history}))
"""


def test_sharded_evolution_matches_one_device_and_restores_onto_one(tmp_path):
    env = dict(os.environ, XLA_FLAGS="--xla_cpu_use_fusion_emitters=false --xla_force_host_platform_device_count=4")
    env.pop("JAX_PLATFORMS", None)
    out = tmp_path / "sharded"
    p = subprocess.run([sys.executable, "-c", SHARDED, str(out)], env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    h = json.loads(p.stdout.strip().splitlines()[-1])
    for a, b in zip(h["four"][0], h["one"][0], strict=True):  # XLA may reorder float sums: 1e-4 relative
        for k in ("best", "mean", "length", "loss"):
            assert abs(a[k] - b[k]) <= 1e-4 * max(1.0, abs(b[k])), (k, a[k], b[k])
    # this process has one device: the checkpoint written with four restores here and goes on
    r = evolve(resume=out, generations=3, outputs=False)
    assert [x["generation"] for x in r.history[0]] == [1, 2, 3]
    strip = lambda rows: [{k: v for k, v in x.items() if k != "seconds"} for x in rows]  # noqa: E731
    assert strip(r.history[0][:2]) == strip(h["four"][0])


def test_islands_migrate_the_best_around_the_ring(tmp_path):
    cfg = settings.override(
        settings.defaults(),
        {
            "episode.seconds": 0.45,
            "ga.population": 8,
            "ga.generations": 3,
            "island.interval": 2,
            "ga.stop_tolerance": 0,
        },
    )
    r = evolve("two_module", None, cfg, seeds=[0, 1, 2], backend="cpu", outputs=False)
    alone = evolve(
        "two_module",
        None,
        settings.override(cfg, {"island.interval": 0}),
        seeds=[0, 1, 2],
        backend="cpu",
        outputs=False,
    )
    strip = lambda rows: [{k: v for k, v in x.items() if k != "seconds"} for x in rows]  # noqa: E731
    for k in range(3):  # before the first migration the islands evolve exactly as lone runs
        assert strip(r.history[k][:2]) == strip(alone.history[k][:2])
    # migrated at generation 2: island k now holds island k-1's best, which it keeps (elitism)
    for k in range(3):
        assert r.history[k][2]["best"] >= max(r.history[(k - 1) % 3][1]["best"], r.history[k][1]["best"]) - 1e-6
