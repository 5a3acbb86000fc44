"""Shared fixtures: tiny structures, short episodes, small populations (CPU, CI-sized)."""

import os

if "XLA_FLAGS" not in os.environ:
    import mtran_jax._env  # noqa: F401  (the project's own XLA flags for this jaxlib, as a user's process has them)

    # the tests compile far more than they run: without its optimisation passes XLA's CPU backend compiles
    # in about two thirds of the time (the suite's processes inherit it; every comparison is within one setting)
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_backend_optimization_level=0".strip()

import jax  # noqa: E402
import pytest  # noqa: E402

import mtran_jax  # noqa: E402, F401  (process defaults before jax loads)

# compiled programs are cached on disk between test runs, and shared with the command-line runs the
# tests start (JAX reads these variables at start-up): the same small programs compile once per suite
CACHE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".jax_cache"))
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", CACHE)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

from mtran_jax import settings  # noqa: E402
from mtran_jax.model import episode  # noqa: E402
from mtran_jax.robot import mjcf, morphology  # noqa: E402


def short(seconds=1.0, **more):
    pairs = {"episode.seconds": seconds, **more}
    return settings.override(settings.defaults(), pairs)


@pytest.fixture(scope="session")
def two_module():
    """The two-module structure with 1 s episodes: (morph, mjm, ep, cfg)."""
    cfg = short(1.0)
    morph = morphology.load("two_module")
    mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
    return morph, mjm, episode.make_episode(mjm, morph, cfg), cfg


@pytest.fixture(scope="session")
def mjx_backend(two_module):
    from mtran_jax.sim import backend

    morph, mjm, ep, cfg = two_module
    return backend.make("mjx", mjm, ep)


@pytest.fixture(scope="session")
def mjx_evaluate(mjx_backend):
    return mjx_backend.evaluate


def pytest_collection_modifyitems(config, items):
    """The end-to-end tests (marked slow) first, in file order: on a few workers the longest start
    early and the short ones fill in around them, so that the workers finish together."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
