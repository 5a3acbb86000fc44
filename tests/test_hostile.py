"""Hostile input: every reader and setting ends bad input with one line (an MtranError naming the file,
key or range), never another exception: one test per class of bad input, with cases of our own."""

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from mtran_jax import ranges, settings, settings_doc
from mtran_jax.errors import MtranError
from mtran_jax.robot import morphology
from mtran_jax.run import runner

pytestmark = pytest.mark.hostile

FILES = {
    "latin-1": '{"name": "caf\xe9"}'.encode("latin-1"),
    "utf-16": json.dumps({"name": "x"}).encode("utf-16"),
    "binary": bytes(range(256)),
    "deep": b"[" * 100_000 + b"]" * 100_000,
    "huge int": b'{"name": ' + b"9" * 50_000 + b"}",
    "NaN": b'{"cpg": {"tau": NaN}}',
    "Infinity": b'{"cpg": {"tau": -Infinity}}',
    "empty": b"",
}


@pytest.mark.parametrize("kind", sorted(FILES))
@pytest.mark.parametrize("reader", ["configuration", "settings"])
def test_a_bad_file_is_one_line(tmp_path, kind, reader):
    p = tmp_path / "bad.json"
    p.write_bytes(FILES[kind])
    with pytest.raises(MtranError) as e:
        morphology.load(str(p)) if reader == "configuration" else settings.from_file(p)
    assert "\n" not in str(e.value) and "bad.json" in str(e.value)


@pytest.mark.parametrize("name", ["", "x" * 5000, "/"])
def test_bad_file_names_are_one_line(tmp_path, name):
    for load in (morphology.load, settings.from_file):
        with pytest.raises(MtranError) as e:
            load(name if name != "/" else str(tmp_path))
        assert "\n" not in str(e.value) and len(str(e.value)) < 400


@pytest.mark.parametrize(
    "pair",
    [
        "episode.seconds=inf",
        "episode.seconds=1e-6",
        "episode.control_dt=1e9",
        "physics.timestep=1e-300",
        "motor.stall_torque=nan",
        "cpg.tau=inf",
        "physics.friction=-1",
        "module.pitch=0",
        "module.shrink=0.1",
        "module.mass_link=-0.1",
        "run.seed=" + "9" * 25,
        "run.keep_checkpoints=0",
        "run.keep_checkpoints=-1",
        "ga.population=" + "1" * 40,
        "physics.terrain_seed=-1",  # numpy's generator takes no negative seed
        "cpg.u_min=9",  # above cpg.u_max: an empty range of initial states
        "cpg.v_min=3",
    ],
)
def test_settings_out_of_range_are_refused_by_key(pair):
    with pytest.raises(MtranError, match=re.escape(pair.split("=")[0])):  # the key, in the error
        settings.override(settings.defaults(), [pair])


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=20,
)
KEYS = [f"{ns}.{k}" for ns, d in settings.defaults().items() for k in d]


@hsettings(max_examples=150, deadline=None)
@given(doc=JSON)
def test_random_json_is_a_structure_or_one_line(doc):
    try:
        morphology.parse(doc, "random")
    except MtranError as e:
        assert "\n" not in str(e)


@hsettings(max_examples=300, deadline=None)
@given(key=st.sampled_from(KEYS), value=JSON)
def test_random_settings_are_valid_or_one_line(key, value):
    try:
        settings.override(settings.defaults(), {key: value})
    except MtranError as e:
        assert "\n" not in str(e)


@pytest.mark.parametrize(
    "text,message",
    [
        ("3-1", "the range 3-1 is empty (write 1-3)"),
        ("0-2,2", "seed 2 appears twice"),
        ("0-10000000000", "10,000,000,001 seeds; one batch takes 1 to 100,000"),  # never built as a list
        (",".join(["0-60000"] * 5000), "seeds"),
        ("99999999999", "seed 99999999999 is not an integer with |value| < 2^31"),  # would share a key
        ("1-", "expected a list like 0-9"),
        ("", "expected a list like 0-9"),
    ],
)
def test_bad_seeds_are_one_line(text, message):
    from mtran_jax import cli

    with pytest.raises(MtranError, match=re.escape(message)):
        cli.parse_seeds(text)


def test_seeds_parse_ranges_lists_and_negatives():
    from mtran_jax import cli

    assert cli.parse_seeds(" 4 - 6 ,9") == [4, 5, 6, 9] and cli.parse_seeds("-2--1") == [-2, -1]
    assert len(cli.parse_seeds(f"0-{ranges.MAX_SEEDS - 1}")) == ranges.MAX_SEEDS
    assert ranges.check_seeds(np.arange(3)) == [0, 1, 2]
    for bad in ([], [1.5], [True], "01", [2**31], range(10**10)):
        with pytest.raises(MtranError, match="^seeds: "):
            ranges.check_seeds(bad)


def test_the_api_refuses_bad_seeds_before_a_folder_exists(tmp_path):
    with pytest.raises(MtranError, match="seed 1 appears twice"):
        runner.evolve("two_module", tmp_path / "r", seeds=[1, 2, 1])
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "change,message",
    [
        ({"connections": [{"active": ["m1"], "passive": "m0"}]}, "unknown module"),
        ({"mirror": 5}, "'mirror' must be a list"),
        ({"mirror": [[True, False]]}, "mirror 0"),
        ({"modules": {"m0": {}}}, "'modules' must be a list"),
        ({"name": ["a"]}, "'name' must be text"),
    ],
)
def test_wrong_types_in_a_configuration_are_named(change, message):
    doc = morphology.read("two_module") | change
    with pytest.raises(MtranError, match=message):
        morphology.parse(doc, "hostile")


def test_a_structure_too_deep_for_the_xml_parser_is_refused_with_its_limit_and_a_way_out():
    from mtran_jax.robot import mjcf

    mods = [{"name": f"m{i}", "active": [2 * i, 0, 0], "passive": [2 * i + 1, 0, 0], "axis": "y"} for i in range(200)]
    chain = morphology.parse({"name": "chain", "modules": mods}, "chain")
    with pytest.raises(MtranError, match=r"600 bodies deep .* physics.root=centre makes it 301"):
        mjcf.build_model(chain)
    cfg = settings.override(settings.defaults(), {"physics.root": "centre"})
    assert mjcf.build_model(chain, cfg).nbody == 601  # the same structure hung from its centre builds


def test_a_deep_body_tree_on_mjx_is_said_to_compile_for_minutes_with_the_shallower_root(tmp_path):
    from mtran_jax.robot import tree

    mods = [{"name": f"m{i}", "active": [2 * i, 0, 0], "passive": [2 * i + 1, 0, 0], "axis": "y"} for i in range(12)]
    chain = {"name": "chain", "modules": mods}
    note = tree.mjx_depth_note(morphology.parse(chain), "first")
    assert "36 bodies deep: mjx compiles every level" in note and "physics.root=centre: 19 deep" in note
    assert tree.mjx_depth_note(morphology.parse(chain), "centre") is None  # hung from its centre: 19 deep
    assert all(tree.mjx_depth_note(morphology.load(n), "first") is None for n in morphology.preset_names())
    logs = []  # the run says it before it builds anything (stopped there by a time limit no start meets)
    with pytest.raises(MtranError, match="reached before the first generation"):
        runner.evolve(chain, tmp_path / "r", backend="mjx", time_limit=1e-3, log=logs.append)
    assert sum("mtran evolve: note: chain's body tree is 36 bodies deep" in line for line in logs) == 1
    logs.clear()
    with pytest.raises(MtranError, match="reached before the first generation"):
        runner.evolve(chain, tmp_path / "c", backend="cpu", time_limit=1e-3, log=logs.append, force=True)
    assert not any("bodies deep" in line for line in logs)  # MuJoCo C runs the levels: nothing to say


def test_validate_judges_a_structure_under_the_settings_given(tmp_path, capsys):
    from mtran_jax import cli

    mods = [{"name": f"m{i}", "active": [2 * i, 0, 0], "passive": [2 * i + 1, 0, 0], "axis": "y"} for i in range(200)]
    (tmp_path / "chain.json").write_text(json.dumps({"name": "chain", "modules": mods}))
    assert cli.main(["validate", str(tmp_path / "chain.json")]) == 2
    assert cli.main(["validate", str(tmp_path / "chain.json"), "--set", "physics.root=centre"]) == 0
    assert "chain: valid (200 modules, 400 CPGs, 199 connections)" in capsys.readouterr().out
    assert cli.main(["validate", "single"]) == 0 and "(1 module, 2 CPGs, 0 connections)" in capsys.readouterr().out


def test_a_start_that_fails_leaves_no_folder_behind(tmp_path, monkeypatch):
    mods = [{"name": f"m{i}", "active": [2 * i, 0, 0], "passive": [2 * i + 1, 0, 0], "axis": "y"} for i in range(200)]
    (tmp_path / "chain.json").write_text(json.dumps({"name": "chain", "modules": mods}))
    with pytest.raises(MtranError, match="bodies deep"):  # refused before the folder is made
        runner.evolve(str(tmp_path / "chain.json"), tmp_path / "deep" / "r", backend="cpu")
    assert not (tmp_path / "deep").exists()

    def broken(*args, **kwargs):  # a failure after the folder exists, before the run wrote anything
        raise MtranError("no backend")

    monkeypatch.setattr(runner, "make_backend", broken)
    with pytest.raises(MtranError, match="no backend"):
        runner.evolve("two_module", tmp_path / "r", backend="cpu")
    assert not (tmp_path / "r").exists()
    (tmp_path / "mine").mkdir()
    with pytest.raises(MtranError, match="no backend"):
        runner.evolve("two_module", tmp_path / "mine", backend="cpu")
    assert (tmp_path / "mine").is_dir()  # a folder the user made stays


def test_a_population_beyond_the_hosts_memory_is_refused_before_anything_is_made(tmp_path):
    from mtran_jax.sim import memory

    cfg = settings.override(settings.defaults(), {"ga.population": 10**9})
    with pytest.raises(MtranError, match=r"need about [\d,.]+ GiB of memory, this machine has"):
        runner.evolve("two_module", tmp_path / "r", cfg, backend="cpu")
    assert not (tmp_path / "r").exists()
    long = settings.override(settings.defaults(), {"episode.seconds": 1e9})  # one episode's COM path alone
    with pytest.raises(MtranError, match=r"setting episode.seconds: one episode of 1e\+09 s needs about"):
        runner.evolve("two_module", tmp_path / "r", long, backend="cpu")
    assert not (tmp_path / "r").exists()
    big = settings.override(settings.defaults(), {"ga.population": 16384})
    memory.check(18, big, 1)  # the batches the GPU sweeps use fit easily (about 20 KiB each on the host)


def test_more_crossover_points_than_the_genome_has_cuts_is_refused():
    from mtran_jax.optim import optimizers

    morph = morphology.load("two_module")
    cfg = settings.override(settings.defaults(), {"ga.crossover_points": 1000})
    with pytest.raises(MtranError, match="ga.crossover_points: at most 15 for 4 CPGs"):
        optimizers.make("ga", cfg, morph)


def test_a_batch_beyond_the_gpus_memory_is_refused_with_the_estimate(tmp_path, monkeypatch):
    from mtran_jax.sim import memory

    monkeypatch.setattr(memory, "device_bytes", lambda: 10 * 2**20)  # a GPU of 10 MiB
    cfg = settings.override(settings.defaults(), {"ga.population": 4096, "episode.seconds": 0.15})
    with pytest.raises(MtranError, match=r"ga.population: 4,096 episodes need about [\d.]+ GiB of device memory"):
        runner.evolve("two_module", tmp_path / "r", cfg, backend="mjx")
    assert not (tmp_path / "r").exists()  # refused before anything was written
    cfg = settings.override(cfg, {"ga.population": 512, "fitness.replicas": 8, "perturb.push_seconds": 0.1})
    with pytest.raises(MtranError, match=r"4,096 episodes need .* seeds or fitness.replicas\)"):
        runner.evolve("two_module", tmp_path / "r", cfg, backend="mjx")


def test_more_devices_than_the_host_has_are_refused_not_cut_to_what_there_is(tmp_path, monkeypatch):
    import jax

    from mtran_jax.sim import backend

    n = jax.local_device_count()
    assert len(backend.local_devices(0)) == n and len(backend.local_devices(n)) == n
    cfg = settings.override(settings.defaults(), {"run.devices": n + 1, "ga.population": 4})
    with pytest.raises(MtranError, match=rf"setting run.devices: {n + 1} devices asked, this host has {n} "):
        runner.evolve("two_module", tmp_path / "r", cfg, backend="mjx")
    assert not (tmp_path / "r").exists()  # refused before anything was written
    from mtran_jax.cli import bench

    with pytest.raises(MtranError, match=rf"--devices: {n + 1} devices asked, this host has {n} "):
        bench.time_mjx(None, None, None, 1, n + 1)  # a benchmark row records this as its error
    monkeypatch.setattr(jax, "process_count", lambda: 2)  # several processes use all their devices, never a part
    with pytest.raises(MtranError, match=r"setting run.devices: 1; a multi-process run uses every process's devices"):
        runner.make_backend("mjx", None, None, 1)
    with pytest.raises(MtranError, match="a multi-process run needs --backend mjx"):
        runner.make_backend("warp", None, None, 0)


def test_typed_settings_are_frozen_namespaces_generated_from_the_defaults():
    import dataclasses

    tree = settings.defaults()
    t = settings.typed(tree)
    for ns, keys in tree.items():
        assert [f.name for f in dataclasses.fields(getattr(t, ns))] == list(keys)  # every key, in order
    assert t.ga.population == 150 and t.motor.stall_torque == 1.9 and t.run.backend == "auto"
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.ga.population = 10
    with pytest.raises(TypeError):  # read-only as a mapping too
        t["ga"]["population"] = 10
    assert t == t.tree and hash(t) == hash(settings.defaults()) and t.tree is not t.tree  # .tree: a copy
    assert (t.survivors, t.control_steps, t.sensor_inputs) == (90, 1000, ())  # floor(0.6 * 150); 15 s / 15 ms
    assert t.population("es") == ("es.population", t.es.population)
    bad = settings.defaults().tree
    bad["ga"]["s_rate"] = 2.0  # a tree edited behind override's back is still checked
    with pytest.raises(MtranError, match="ga.s_rate: must be in"):
        settings.typed(bad)


@pytest.mark.parametrize(
    "args, said",
    [
        (["--width", "0", "--out", "p.png"], "--width 0: must be 1 to 8192 pixels"),
        (["--height", "16384", "--out", "p.png"], "--height 16384: must be 1 to 8192 pixels"),  # beyond GL's buffer
        (["--out", "picture"], "--out {d}/picture: name a picture file (.png, .jpg, ...), not no suffix"),
        (["--out", "p.xyz"], "--out {d}/p.xyz: name a picture file"),
        (["--out", "/proc/forbidden/p.png"], "--out /proc/forbidden: No such file or directory"),  # folders made
    ],
)
def test_a_picture_that_cannot_be_written_is_one_line(tmp_path, args, said, capsys):
    from mtran_jax import cli

    args = [a if not a.endswith(("png", "xyz", "picture")) or a.startswith("/") else str(tmp_path / a) for a in args]
    assert cli.main(["show", "two_module", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert said.format(d=tmp_path) in err and len(err.splitlines()) == 1 and not list(tmp_path.iterdir())


ROW = {"generation": 1, "best": 2.0, "mean": 1.0, "speed": 0.01, "frequency": 0.9}


@pytest.mark.parametrize(
    "text,message",
    [
        (b"[1]\n", "line 1 is not a generation's row (no number for generation, best, mean, speed, frequency)"),
        (json.dumps(ROW).encode() + b'\n{"generation": 2, "best": "x"}\n', "line 2 is not a generation's row"),
        (json.dumps(ROW | {"mean": True}).encode(), "(no number for mean)"),
        (json.dumps(ROW | {"generation": None}).encode(), "(no number for generation)"),  # null is NaN only for terms
        (json.dumps(ROW).encode()[:30], "line 1 is not JSON"),  # cut short
        (b"\xe9\xff", "not UTF-8 text (byte 0)"),
        (b"[" * 100_000, "line 1 is not JSON"),
    ],
)
def test_a_damaged_metrics_file_is_one_line(tmp_path, text, message):
    from mtran_jax.run import compare, runs

    (tmp_path / "metrics.jsonl").write_bytes(text)
    (tmp_path / "config.json").write_text(json.dumps({"configuration": morphology.read("two_module"),
                                                      "settings": settings.defaults().tree, "seeds": [0]}))  # fmt: skip
    for read in (lambda: compare.compare([tmp_path], tmp_path / "c"), lambda: runs.load(tmp_path)):
        with pytest.raises(MtranError, match=re.escape(message)):
            read()


def test_a_generation_without_a_valid_individual_is_strict_json_and_reads_back(tmp_path):
    from mtran_jax.run import callbacks, compare
    from mtran_jax.run import folder as runfolder

    rows = [ROW, ROW | {"generation": 2, "speed": float("nan"), "frequency": float("nan"), "length": float("-inf")}]
    callbacks.write_metrics(tmp_path, [0], [rows])
    text = (tmp_path / "metrics.jsonl").read_text()
    strict = [
        json.loads(line, parse_constant=lambda c: pytest.fail(f"{c} in metrics.jsonl")) for line in text.splitlines()
    ]
    assert strict[1]["speed"] is None and strict[1]["length"] is None and strict[0] == ROW
    back = runfolder.read_history(tmp_path / "metrics.jsonl")
    assert np.isnan(back[1]["speed"]) and np.isnan(back[1]["length"]) and back[0] == ROW
    doc = compare.compare([tmp_path], tmp_path / "c")
    assert doc["runs"][0]["best_fitness"] == max(r["best"] for r in rows)
    json.loads((tmp_path / "c" / "compare.json").read_text(), parse_constant=lambda c: pytest.fail(c))


def test_compare_refuses_a_run_given_twice(tmp_path):
    from mtran_jax.run import compare

    for name in ("seed_0", "seed_1"):
        (tmp_path / "b" / name).mkdir(parents=True)
        (tmp_path / "b" / name / "metrics.jsonl").write_text(json.dumps(ROW) + "\n")
    (tmp_path / "link").symlink_to(tmp_path / "b" / "seed_1")
    assert len(compare.runs([tmp_path / "b"])) == 2
    with pytest.raises(MtranError, match=r"seed_1: given twice$"):
        compare.runs([tmp_path / "b", tmp_path / "b" / "seed_1"])
    with pytest.raises(MtranError, match=r"link: given twice \(also as .*seed_1\)"):
        compare.runs([tmp_path / "b", tmp_path / "link"])


def test_an_out_that_is_a_file_is_one_line(tmp_path, capsys):
    from mtran_jax import cli

    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "metrics.jsonl").write_text(json.dumps(ROW) + "\n")
    (tmp_path / "f").write_text("mine")
    assert cli.main(["compare", str(tmp_path / "r"), "--out", str(tmp_path / "f")]) == 2
    assert capsys.readouterr().err.strip() == f"mtran compare: error: {tmp_path / 'f'}: a file, not a folder"
    assert (tmp_path / "f").read_text() == "mine"


@pytest.mark.parametrize(
    "key,hint",
    [("GA.S_RATE", "(did you mean ga.s_rate?)"), ("Ga.Population", "(did you mean ga.population?)"), ("", "")],
)
def test_an_unknown_setting_suggests_the_key_meant(key, hint):
    with pytest.raises(MtranError, match=re.escape(f"unknown setting {key!r}") + ".*" + re.escape(hint)):
        settings.override(settings.defaults(), {key: 1})


def test_a_runs_own_file_gives_its_settings(tmp_path):
    saved = settings.override(settings.defaults(), {"ga.s_rate": 0.5, "cpg.k": 4.0})
    run_file = {"configuration": morphology.read("two_module"), "fitness": 1.0, "settings": saved.tree}
    (tmp_path / "best.json").write_text(json.dumps(run_file))
    assert settings.from_file(tmp_path / "best.json") == saved
    (tmp_path / "other.json").write_text(json.dumps({"settings": {"ga": {"s_rate": 0.5}}}))  # not a run's file
    with pytest.raises(MtranError, match="unknown namespace 'settings'"):
        settings.from_file(tmp_path / "other.json")


def test_the_api_takes_part_of_a_tree_and_refuses_a_malformed_one(tmp_path):
    part = {"ga": {"population": 4}}
    assert settings.complete(part) == settings.override(settings.defaults(), {"ga.population": 4})
    assert settings.complete("calibrated") == settings.from_file("calibrated") and settings.complete(None)
    for bad, said in [({"ga": 5}, "expected {namespace"), (5, "expected {namespace"), ({"ga": {"popultion": 4}},
                      "unknown setting 'ga.popultion'"), ({"gaa": {}}, "unknown namespace 'gaa'")]:  # fmt: skip
        with pytest.raises(MtranError, match=re.escape(said)):
            runner.evolve("two_module", tmp_path / "r", bad)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "weights, init, said",
    [
        ([[0, 0.5], [1, 0]], [[0.0] * 4] * 2, "weights[0][1] = 0.5: must be -1, 0 or 1"),  # an int8 cast made it 0
        ([[0, 300], [1, 0]], [[0.0] * 4] * 2, "weights[0][1] = 300: must be -1, 0 or 1"),  # and this an overflow
        ([[0, 1], [1, -1]], [[0.0] * 4] * 2, "weights[1][1] = -1: must be 0: a CPG does not connect to itself"),
        ([[0, 1], [1, 0]], [[0.0] * 4, [0.0, 0.0, 1e39, 0.0]], "init[1][2] = 1e+39: not a finite float32"),
        ([[0, 1], [1, 0]], [[0.0] * 4], "shapes (2, 2) and (1, 4) do not fit 2 CPGs"),
    ],
)
def test_a_genome_file_is_checked_entry_by_entry(weights, init, said):
    from mtran_jax.model import genome

    with pytest.raises(MtranError, match=re.escape(said)):
        genome.from_json({"weights": weights, "init": init}, 2)
    with pytest.raises(
        MtranError, match=r"genome: (weights|init)\[0\]|shapes \(1, 2, 2\)"
    ):  # a genomes.json: K of them
        genome.from_json({"weights": [weights], "init": [init]}, 2, batch=True)
    g = genome.from_json({"weights": [[0, 1], [-1, 0]], "init": [[0.5, 0, 0, 0.25]] * 2}, 2)
    assert g.weights.dtype == np.int8 and g.init.dtype == np.float32 and int(g.weights[1, 0]) == -1


@pytest.mark.parametrize(
    "doc, said",
    [
        ({"name": "c", "modules": []}, "--genome {f}: a configuration, not a gait (run `mtran simulate {f}`)"),
        ({"weights": [[0]], "init": [[0, 0, 0, 0]]}, "--genome {f}: names no configuration; give one too"),
    ],
)
def test_a_genome_file_that_names_no_structure_says_what_it_is(tmp_path, capsys, doc, said):
    from mtran_jax import cli

    f = tmp_path / "g.json"
    f.write_text(json.dumps(doc))
    assert cli.main(["simulate", "--genome", str(f), "--out", str(tmp_path / "sim")]) == 2
    err = capsys.readouterr().err.strip()
    assert said.format(f=f) in err and len(err.splitlines()) == 1 and not (tmp_path / "sim").exists()


def test_a_json_file_with_a_key_twice_is_refused_and_a_byte_order_mark_is_not(tmp_path):
    robot = morphology.read("two_module")
    path = tmp_path / "robot.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(robot).encode())  # UTF-8 as Notepad saves it
    assert morphology.load(str(path)) == morphology.load("two_module")
    text = json.dumps(robot).replace('"posture": [0, 0]', '"posture": [0, 0], "posture": [45, 0]', 1)
    path.write_text(text)  # the second posture would win without a word
    with pytest.raises(MtranError, match=re.escape(f"{path}: key 'posture' given twice in one object")):
        morphology.load(str(path))


def test_every_number_setting_has_a_range_and_a_magnitude_bound():
    """None left out: cpg.k=1e308 ran, every individual failed, numpy's overflow warning leaked."""
    d = settings.defaults()
    numbers = [
        f"{ns}.{k}" for ns in d for k, v in d[ns].items() if isinstance(v, int | float) and not isinstance(v, bool)
    ]
    assert sorted(set(numbers) - set(settings.RANGES)) == []
    for key in numbers:
        if isinstance(settings.defaults()[key.split(".")[0]][key.split(".")[1]], float):
            with pytest.raises(MtranError, match=re.escape(f"setting {key}: 1e+308 is out of range")):
                settings.override(settings.defaults(), {key: 1e308})


def test_every_setting_is_documented_once_and_the_page_is_in_step():
    keys = {f"{ns}.{k}" for ns, d in settings.defaults().items() for k in d}
    assert set(settings_doc.DOC) == keys  # none missing, none stale
    page = (Path(__file__).parent.parent / "docs" / "settings.md").read_text()
    assert page == settings.page(), "docs/settings.md: python -m mtran_jax.settings > docs/settings.md"
    ga = {f.name: f.metadata for f in dataclasses.fields(type(settings.defaults().ga))}
    assert ga["s_rate"]["doc"] == settings_doc.DOC["ga.s_rate"] and ga["s_rate"]["range"] == "must be in (0, 1)"
    assert dataclasses.fields(type(settings.defaults().sensory))[0].metadata["range"][0] == "none"
