"""The options every command shares: the settings from --settings, --set and the shortcut options, and the
embedded default job."""

from __future__ import annotations

from ..errors import MtranError
from ..settings import CHOICES, presets

DEFAULT_JOB = {"config": "four_legged", "ga.population": 40, "ga.generations": 50}


PAPER = {"ga.population": 150, "ga.generations": 150, "episode.seconds": 15.0}


def _set_keys(args) -> dict[str, str]:
    """The keys the --set pairs name: key -> its pair."""
    return {p.split("=", 1)[0].strip(): p for p in getattr(args, "set", None) or []}


def settings_from(args, base=None):
    from .. import settings as S

    cfg = base or S.defaults()
    if getattr(args, "settings", None):
        cfg = S.from_file(args.settings, cfg)
    pairs = {}
    if getattr(args, "paper", False):
        pairs.update(PAPER)
    optimizer = getattr(args, "optimizer", None) or cfg.run.optimizer
    for key, opt in (
        (cfg.population(optimizer)[0], "population"),
        ("ga.generations", "generations"),
        ("run.seed", "seed"),
        ("episode.seconds", "seconds"),
        ("physics.terrain", "terrain"),
    ):
        v = getattr(args, opt, None)
        if v is not None:
            pairs[key] = v
            if key in _set_keys(args):  # --set is applied last: it would win without a word
                raise MtranError(f"--{opt} {v} and --set {_set_keys(args)[key]} set the same setting: give one of them")
    cfg = S.override(cfg, pairs)
    return S.override(cfg, args.set or [])


def settings_help() -> str:
    return (
        "a JSON settings file (namespaced keys), a run's config.json or best.json, or a shipped preset: "
        + ", ".join(presets())
    )


def common(p, settings=True):
    if settings:
        p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a setting, e.g. cpg.k=8")
        p.add_argument("--settings", metavar="FILE", help=settings_help())
        p.add_argument("--terrain", choices=CHOICES["physics.terrain"])
