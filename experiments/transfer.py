"""The transfer gap: do gaits evolved in one world walk in others, and on other backends?

For each configuration, each replica count K (``fitness.replicas``) and each CPG model (``--sensory``: the
paper's, ``none``, or one that feels its blocks, ``sensory.inputs``), a batch of seeds evolves
(K = 1: one unperturbed episode per genome, the paper's rule; K > 1: the K perturbed worlds of
``mtran_jax.sim.worlds`` per genome, scored by ``--stat``); each seed's best gait is then evaluated on every
backend of ``--eval-backends``, unperturbed and on ``--worlds`` fresh perturbed worlds (a key no run
drew from). Reported per gait and backend: the unperturbed fitness, the median / q25 / q10 / min fitness
over the fresh worlds and their ratio to the unperturbed fitness on the same backend ("keeps") and on the
backend the gait evolved on ("keeps_own"), speed median and spread, the chaos spread on the cpu backend
(``robustness.chaos`` copies, initial states scaled by 1 +- ``robustness.chaos_scale``); per run the cost of
a generation.
``--best`` adds shipped gaits (K as evolved: their file's ``fitness.replicas``, else 1; ``--best-backend`` names
where they evolved).

  python experiments/transfer.py --out runs/transfer --configs four_legged wheel thread --replicas 1 8
  python experiments/transfer.py --out runs/transfer --population 20 --generations 5 --seconds 3   # reduced
  python experiments/transfer.py --out runs/robust --configs wheel --replicas 1 8 --sensory none attitude
  python experiments/transfer.py --out runs/transfer --best mtran_jax/gaits/wheel_calibrated_best.json --generations 0
  python experiments/transfer.py --replot docs/results/robust_cpu_reduced.json   # its plot, follow-ups included
"""

from __future__ import annotations

import json
import shlex
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import mtran_jax  # noqa: F401
from mtran_jax import backends, settings
from mtran_jax.analysis import robustness
from mtran_jax.cli import Parser, at_least, fidelity, parse_seeds, script
from mtran_jax.errors import MtranError
from mtran_jax.jsonfile import json_text
from mtran_jax.model import episode, genome
from mtran_jax.robot import mjcf, morphology
from mtran_jax.run import runner
from mtran_jax.sim import worlds

FRESH_KEY = 2**31 - 7  # the fresh worlds' key: no run's optimizer key folds into it


def fresh_worlds(cfg, mjm, ep, count: int) -> worlds.World:
    r = worlds.ranges(cfg.perturb, ep.control_dt, worlds.structure_mass(mjm))
    return worlds.for_generation(jax.random.PRNGKey(FRESH_KEY), r, count, ep.num, mjm.nbody, ep.n_ctrl)


class Judge:
    """Judges gaits on each backend, unperturbed and on ``count`` fresh worlds, keeping one model, its
    fresh worlds and one backend per physics, so the gaits of one configuration share compiled episodes."""

    def __init__(self, names: list[str], count: int):
        self.names, self.count, self.made = names, count, {}

    def physics(self, morph, cfg):  # the replica settings change the run, not the model or the episode
        fit = {k: v for k, v in cfg["fitness"].items() if k not in ("replicas", "replica_stat")}
        key = (repr(morph), json.dumps(cfg.tree | {"fitness": fit}, sort_keys=True))
        if key not in self.made:
            mjm = mjcf.build_model(morph, cfg, connection_sensors=False)
            ep = episode.make_episode(mjm, morph, cfg)
            sims = {n: runner.make_backend(n, mjm, ep, sizes=runner.pool_sizes(n, mjm, cfg)) for n in self.names}
            self.made[key] = (fresh_worlds(cfg, mjm, ep, self.count), sims, mjm, ep)
        return self.made[key]

    def chaos(self, morph, cfg, g: genome.Genome, seed: int) -> dict | None:
        """The gait's chaos spread on the cpu backend (``analysis.robustness``, no fresh worlds)."""
        _, sims, mjm, ep = self.physics(morph, cfg)
        if "cpu" not in sims:
            return None
        probe = settings.override(cfg, {"robustness.worlds": 0})
        rec = robustness.judge(sims["cpu"], jax.tree.map(lambda x: np.asarray(x)[None], g), [seed], probe, mjm, ep)
        return None if not rec else rec[0].get("chaos")

    def __call__(self, morph, cfg, g: genome.Genome) -> dict:
        w, sims, _, _ = self.physics(morph, cfg)
        many = jax.tree.map(lambda x: jnp.broadcast_to(jnp.asarray(x), (self.count,) + x.shape), g)
        out = {}
        for name, sim in sims.items():
            one = jax.device_get(sim.evaluate(jax.tree.map(lambda x: jnp.asarray(x)[None], g)))
            m = jax.device_get(sim.evaluate(many, w))
            f0, f, s = float(one.fitness[0]), np.asarray(m.fitness), 100 * np.asarray(m.speed)
            out[name] = {
                "fitness": f0,
                "speed_cm_s": 100 * float(one.speed[0]),
                "worlds_fitness_median": float(np.median(f)),
                "worlds_fitness_q10": float(np.quantile(f, 0.1)),
                "worlds_fitness_q25": float(np.quantile(f, 0.25)),
                "worlds_fitness_min": float(f.min()),
                "keeps": float(np.median(f) / f0) if f0 > 0 else None,
                "worlds_speed_cm_s_median": float(np.nanmedian(s)),
                "worlds_speed_cm_s_iqr": [float(np.nanquantile(s, 0.25)), float(np.nanquantile(s, 0.75))],
                "worlds_valid": int(np.sum(m.valid)),
            }
        return out

    def close(self) -> None:
        for _, sims, _, _ in self.made.values():
            for sim in sims.values():
                sim.close()


def evolved(config: str, k: int, inputs: str, args, base) -> list[dict]:
    """The seeds' runs of ``config`` at K = ``k`` with the CPG model ``inputs`` (continued where a folder
    holds them): per seed, the best gait and the cost per generation."""
    cfg = settings.override(
        base,
        {
            "ga.population": args.population,
            "ga.generations": args.generations,
            "episode.seconds": args.seconds,
            "fitness.replicas": k,
            "fitness.replica_stat": args.stat,
            "sensory.inputs": inputs,
        },
    )
    folder = args.out / config / (f"K{k}" if inputs == "none" else f"K{k}_{inputs}")
    seeds = parse_seeds(args.seeds)
    if (folder / "config.json").exists():
        r = runner.evolve(resume=folder, cfg=cfg, seeds=seeds, outputs=False)
    else:
        r = runner.evolve(config, folder, cfg, seeds=seeds, backend=args.backend, force=True, outputs=False)
    rows = []
    runner.finished(r)
    for s, best, hist in zip(seeds, r.best, r.history, strict=True):
        per = [h["seconds"] for h in hist[1:]] or [h["seconds"] for h in hist]
        rows.append(
            {
                "configuration": config,
                "replicas": k,
                "sensory": inputs,
                "seed": s,
                "fitness_evolved": best["fitness"],
                "seconds_per_generation": float(np.median(per)),
                "evolved_on": json.loads((folder / "config.json").read_text())["backend"],
                "genome": jax.tree.map(np.asarray, best["genome"]),
                "selection": best.get("selection"),  # robustness.select's choice, None when off
                "cfg": cfg,
            }
        )
    return rows


def gait_file(out: Path, config: str, r: dict) -> Path:
    """An evolved gait as a file ``mtran simulate --genome`` and the experiments replay (its structure,
    genome and settings): ``gaits/<config>_K<k>_<inputs>_seed<s>.json``."""
    path = out / "gaits" / f"{config}_K{r['replicas']}_{r['sensory']}_seed{r['seed']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"configuration": config, "seed": r["seed"], "fitness": r["fitness_evolved"]}
    path.write_text(json_text(doc | {"genome": genome.to_json(r["genome"]), "settings": r["cfg"]}, indent=1))
    return path


def with_own(judged: dict, own: str | None) -> dict:
    """Adds "keeps_own": each backend's median over the worlds against the unperturbed fitness on the
    backend the gait evolved on (where it was judged too)."""
    f0 = judged[own]["fitness"] if own in judged else None
    for j in judged.values():
        j["keeps_own"] = j["worlds_fitness_median"] / f0 if f0 is not None and f0 > 0 else None
    return judged


def table(rows: list[dict], names: list[str]) -> str:
    head = (
        "| gait | K | inputs | s/gen | chaos | "
        + " | ".join(f"{b}: fitness, worlds median (keeps; of the evolving backend's), speed cm/s" for b in names)
        + " |"
    )
    lines = [head, "|" + "---|" * (5 + len(names))]
    for r in rows:
        cells = []
        for b in names:
            j = r["judged"][b]
            keeps = "-" if j["keeps"] is None else f"{100 * j['keeps']:.0f}%"
            own = "" if j.get("keeps_own") is None else f"; {100 * j['keeps_own']:.0f}%"
            lo, hi = j["worlds_speed_cm_s_iqr"]
            cells.append(f"{j['fitness']:.1f}, {j['worlds_fitness_median']:.1f} ({keeps}{own}), {lo:.1f}-{hi:.1f}")
        cost = "-" if r.get("seconds_per_generation") is None else f"{r['seconds_per_generation']:.2f}"
        chaos = "-" if not (r.get("chaos") or {}).get("spread") else f"{100 * r['chaos']['spread']:.2g}%"
        inputs = r.get("sensory", "none")
        lines.append(f"| {r['gait']} | {r['replicas']} | {inputs} | {cost} | {chaos} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cells(rows: list[dict], entries: dict | None = None) -> dict[str, dict[str, list[dict]]]:
    """Configuration -> cell label -> its gaits: the rows by (K, inputs), and each follow-up entry of a
    study JSON (a dict with ``command`` and ``rows``) as a cell of its own, labelled by its command's
    ``--stat`` and ``--set`` flags, or by its ``label`` where the flags would not say how its gaits
    were evolved (gaits judged with ``--best`` under their own settings)."""
    out: dict[str, dict[str, list[dict]]] = {}
    groups = [("", rows)] + [(f"\n{e['label']}" if e.get("label") else _flags(e["command"]), e["rows"])
                             for e in (entries or {}).values()
                             if isinstance(e, dict) and {"command", "rows"} <= set(e)]  # fmt: skip
    for flags, group in groups:
        for r in group:
            label = f"K={r['replicas']}\n{r.get('sensory', 'none')}{flags}"
            out.setdefault(r["gait"].split()[0], {}).setdefault(label, []).append(r)
    return out


def _flags(command: str) -> str:
    words, said = shlex.split(command), []
    for flag, value in zip(words, words[1:], strict=False):
        if flag == "--stat" and value != "mean":
            said.append(value)
        elif flag == "--set":
            key, _, v = value.partition("=")
            if key == "robustness.select_worlds":  # a detail of the choice: its command keeps it
                continue
            said.append(f"{key.split('.')[-1].removeprefix('attitude_')}={v}")
    return "".join(f"\n{x}" for x in said)


def plot(rows: list[dict], names: list[str], path: Path, entries: dict | None = None) -> None:
    """Per configuration, each cell on the x axis: every gait's median over the fresh worlds (filled) and
    its unperturbed fitness (hollow) on each backend; below, where the configuration has a plain K = 1
    cell, each gait's worst backend: its share against its speed over the worlds as a multiple of the
    plain K = 1 cell's (dots; a ring: the cell, the median over its seeds), against the robust-gait
    study's wheel target (docs/results.md: share >= 80%, speed >= 1.5x, on every backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_config = cells(rows, entries)
    plain = "K=1\nnone"
    n, two = len(by_config), any(plain in c and len(c) > 1 for c in by_config.values())
    width = max(6.0, 0.8 * max(len(c) for c in by_config.values()))  # inches per configuration
    fig, axes = plt.subplots(1 + two, n, figsize=(width * n, 3.8 * (1 + two)), dpi=100, squeeze=False)
    for col, (config, mine) in enumerate(by_config.items()):
        ax = axes[0, col]
        for x, gaits in enumerate(mine.values()):
            for b, (name, color) in enumerate(zip(names, ("C0", "C1", "C2", "C3"), strict=False)):
                for r in gaits:
                    j = r["judged"][name]
                    first = col == 0 and x == 0 and r is gaits[0]
                    ax.plot(
                        x + 0.12 * (b - 1), j["worlds_fitness_median"], "o", color=color, label=name if first else None
                    )
                    ax.plot(x + 0.12 * (b - 1), j["fitness"], "o", mfc="none", color=color, alpha=0.5)
        ax.set_xticks(range(len(mine)), list(mine), fontsize=7)
        ax.set_title(config)
        ax.set_ylabel("fitness (eq. 7)")
        ax.grid(alpha=0.3)
        if two:
            _target(axes[1, col], mine, names, plain)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("each gait: median over the fresh worlds (filled), unperturbed (hollow)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _target(ax, mine: dict[str, list[dict]], names: list[str], plain: str) -> None:
    import matplotlib

    def values(gaits, key):  # gaits x backends; nan where a value is missing (no valid world, fitness <= 0)
        return np.array(
            [[np.nan if r["judged"][b][key] is None else r["judged"][b][key] for b in names] for r in gaits]
        )

    ref = np.nanmedian(values(mine[plain], "worlds_fitness_median"), 0) if plain in mine else np.zeros(1)
    if len(mine) < 2 or not np.all(ref > 0):  # no plain cell that moves to measure speed by
        ax.axis("off")
        return
    ax.fill_between([1.5, 100], 0.8, 10, color="C2", alpha=0.12, label="the wheel's target")
    tab20 = matplotlib.colormaps["tab20"]  # a colour per cell: a study has more than ten
    top = 1.3
    for c, (label, gaits) in enumerate(mine.items()):
        speed, share = values(gaits, "worlds_fitness_median") / ref, values(gaits, "keeps")
        x, y = speed.min(1), share.min(1)  # each gait's worst backend
        ax.plot(x, np.minimum(y, top - 0.03), ".", color=tab20(c % 20), alpha=0.7)
        with warnings.catch_warnings():  # a backend with no value for any seed: the cell has no point
            warnings.simplefilter("ignore", RuntimeWarning)
            cx, cy = np.nanmedian(speed, 0).min(), np.nanmedian(share, 0).min()  # the cell: median over its seeds
        ax.plot(cx, min(cy, top - 0.03), "o", ms=10, mfc="none", color=tab20(c % 20), label=label.replace("\n", " "))
    ax.set_xscale("log")
    ax.set_xlim(0.05, 20)
    ax.set_ylim(0, top)
    ax.axvline(1.0, color="k", lw=0.6, alpha=0.5)
    ax.set_xlabel("worst backend: median over the worlds, x the plain K = 1 cell's")
    ax.set_ylabel(f"worst backend: share of unperturbed (at most {top})")
    ax.legend(fontsize=6, ncol=2, loc="lower right")
    ax.grid(alpha=0.3, which="both")


def replot(path: Path) -> dict:
    """Redraws a study's plot beside its JSON (``transfer.json``, or a docs file that adds follow-up
    entries: ``{"command": ..., "rows": [...]}`` under keys of their own)."""
    try:
        doc = json.loads(path.read_text())
        rows = doc["rows"]
        names = list(rows[0]["judged"])
    except (OSError, ValueError, KeyError, IndexError, TypeError) as e:
        raise MtranError(f"--replot {path}: not a study's JSON ({type(e).__name__}: {e})") from None
    plot(rows, names, path.with_suffix(".png"), entries=doc)
    print(path.with_suffix(".png"))
    return doc


def main(argv=None) -> dict:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/transfer"))
    ap.add_argument("--configs", nargs="+", default=["four_legged", "wheel", "thread"])
    ap.add_argument("--replicas", nargs="+", type=at_least(1), default=[1, 8])
    ap.add_argument("--stat", default="mean", choices=settings.CHOICES["fitness.replica_stat"])
    ap.add_argument("--sensory", nargs="+", default=["none"], choices=settings.CHOICES["sensory.inputs"])
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--population", type=int, default=150)
    ap.add_argument("--generations", type=at_least(0), default=150, help="0: evaluate --best gaits only")
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--backend", default="auto", choices=backends.CHOICES, help="the backend runs evolve on")
    ap.add_argument("--eval-backends", nargs="+", default=["cpu", "mjx", "warp"], choices=backends.NAMES)
    ap.add_argument("--worlds", type=at_least(1), default=32, help="fresh perturbed worlds per gait")
    ap.add_argument("--best", nargs="*", type=Path, default=[], help="best.json gaits to judge as well")
    ap.add_argument("--best-backend", choices=backends.NAMES, help="the backend the --best gaits evolved on")
    ap.add_argument("--settings", default=None, help="a settings file or shipped preset")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting on top (repeatable)")
    ap.add_argument("--replot", type=Path, metavar="STUDY.json", help="only redraw STUDY.png from a study's JSON")
    args = ap.parse_args(argv)
    if args.replot:
        return replot(args.replot)
    if args.generations == 0 and not args.best:  # it would judge nothing and write an empty table
        raise MtranError("--generations 0 judges the --best gaits only: give --best, or generations to evolve")
    args.out.mkdir(parents=True, exist_ok=True)
    names = [b for b in args.eval_backends if b != "warp" or backends.warp_available()]
    base = settings.override(settings.load(args.settings), args.set)
    rows = []

    def save() -> dict:  # after every gait: a call cut short keeps what it judged
        doc = {
            "device": jax.devices()[0].device_kind,
            "settings": {
                k: getattr(args, k) for k in ("population", "generations", "seconds", "stat", "seeds", "worlds")
            },
            "settings_preset": args.settings,
            "set": args.set,
            "evolved_on": args.backend,
            "rows": rows,
        }
        (args.out / "transfer.json").write_text(json_text(doc, indent=1))
        (args.out / "transfer.md").write_text(table(rows, names) + "\n")
        plot(rows, names, args.out / "transfer.png")
        print(json_text(rows[-1]), flush=True)
        return doc

    doc, judge = None, Judge(names, args.worlds)
    for path in args.best:
        morph, saved, g = fidelity.load_genomes(path, top=1)
        cfg = settings.override(
            settings.override(settings.load(args.settings, saved=saved.get("settings")), args.set),
            {"episode.seconds": args.seconds},
        )
        g1 = jax.tree.map(lambda x: np.asarray(x[0]), g)
        judged = with_own(judge(morph, cfg, g1), args.best_backend)
        k = (saved.get("settings") or {}).get("fitness", {}).get("replicas", 1)  # as evolved: its own settings
        row = {"gait": str(path), "replicas": k, "sensory": cfg["sensory"]["inputs"], "evolved_on": args.best_backend}
        rows.append(row | {"chaos": judge.chaos(morph, cfg, g1, 0), "judged": judged})
        doc = save()
    for config in args.configs if args.generations > 0 else []:
        for inputs in args.sensory:
            for k in args.replicas:
                for r in evolved(config, k, inputs, args, base):
                    morph = morphology.load(config)
                    judged = with_own(judge(morph, r["cfg"], r["genome"]), r["evolved_on"])
                    row = {
                        "gait": f"{config} seed {r['seed']}",
                        **{x: r[x] for x in ("replicas", "sensory", "seed", "fitness_evolved", "evolved_on")},
                        "selection": r["selection"],
                        "genome": genome.to_json(r["genome"]),
                        "chaos": judge.chaos(morph, r["cfg"], r["genome"], r["seed"]),
                    }
                    rows.append(row | {"seconds_per_generation": r["seconds_per_generation"], "judged": judged})
                    gait_file(args.out, config, r)
                    doc = save()
    judge.close()
    print(table(rows, names))
    return doc


if __name__ == "__main__":
    script(main)
