import json

import mujoco
import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from mtran_jax import ConfigurationError, settings
from mtran_jax.model import episode
from mtran_jax.robot import mjcf, morphology, tree
from mtran_jax.sim import simulate

PRESETS = morphology.preset_names()
SIZES = {"four_legged": 9, "h_shaped": 9, "wheel": 6, "thread": 4, "four_legged_b": 5, "single": 1, "two_module": 2}


def test_every_named_preset_exists_with_its_size():
    assert set(SIZES) | {"six_legged"} == set(PRESETS)
    for name, n in SIZES.items():
        assert len(morphology.load(name).modules) == n
    assert len(morphology.load("six_legged").modules) >= 11


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("module_collision", [False, True])
def test_preset_builds_for_mujoco_and_mjx(name, module_collision):
    from mujoco import mjx

    from mtran_jax.sim import mjx as rollout  # noqa: F401  (quiet mjx import)

    cfg = settings.override(settings.defaults(), {"physics.module_collision": module_collision})
    morph = morphology.load(name)
    m = mjcf.build_model(morph, cfg)
    assert m.nu == 2 * len(morph.modules)
    assert m.njnt == 1 + 2 * len(morph.modules)  # the free root and two hinges per module
    assert np.isclose(m.body_mass.sum(), 0.4 * len(morph.modules))
    mjx.put_model(m)


@pytest.mark.parametrize("name", PRESETS)
def test_preset_rests_and_holds_its_posture(name):
    """Joints held at the posture by a position servo through the motors: within 2 deg for 2 s."""
    cfg = settings.override(settings.defaults(), {"episode.seconds": 2.01})
    morph = morphology.load(name)
    m = mjcf.build_model(morph, cfg)
    ep = episode.make_episode(m, morph, cfg)
    d = mjcf.init_data(m)
    low = mjcf._lowest_point(m, d)
    assert abs(low) < 1e-6  # lowest point on the ground
    target = np.tile(morph.posture_rad(), (ep.n_ctrl, 1))
    metrics, traj = simulate.run(m, ep, playback=target)
    assert np.isfinite(traj.qpos).all()
    err = np.degrees(np.abs(traj.angles - morph.posture_rad()))
    assert err.max() < 2.0, f"{name}: posture drifted {err.max():.2f} deg"


def test_wheel_loop_closes_and_rolls_when_pushed():
    cfg = settings.override(settings.defaults(), {"episode.seconds": 3.0})
    morph = morphology.load("wheel")
    m = mjcf.build_model(morph, cfg)
    d = mjcf.init_data(m)
    ((name, dp, da),) = mjcf.loop_residuals(m, d)
    assert dp < 1e-4 and da < 1e-4  # far inside the 1 mm, 1 deg tolerance
    ep = episode.make_episode(m, morph, cfg)
    top = int(
        np.argmax([d.xpos[m.body(f"{mm.name}_{k}").id][2] for mm in morph.modules for k in ("active", "passive")])
    )
    body = m.body(f"{morph.modules[top // 2].name}_{'active' if top % 2 == 0 else 'passive'}").id

    def push(t, data):
        data.xfrc_applied[:] = 0
        if t < 0.5:
            data.xfrc_applied[body, 0] = 3.0  # N, horizontal at the top

    target = np.tile(morph.posture_rad(), (ep.n_ctrl, 1))
    metrics, traj = simulate.run(m, ep, playback=target, push=push)
    assert np.linalg.norm(traj.com[-1, :2] - traj.com[0, :2]) >= 0.12  # one module length
    assert np.degrees(np.abs(traj.angles - morph.posture_rad())).max() < 5.0


def _one(**module):
    base = {"name": "m0", "active": [0, 0, 0], "passive": [1, 0, 0], "axis": "y"}
    return {"modules": [{**base, **module}]}


def _two(**second):
    first = {"name": "m0", "active": [0, 0, 0], "passive": [1, 0, 0], "axis": "y"}
    return {"modules": [first, {"name": "m1", "active": [2, 0, 0], "passive": [3, 0, 0], "axis": "y", **second}]}


INVALID = [
    ("unknown top key", {"modules": _one()["modules"], "modlues": []}, "unknown key 'modlues'"),
    ("misspelt module key", {"modules": [{**_one()["modules"][0], "axsi": "y"}]}, "unknown key 'axsi'"),
    ("missing field", {"modules": [{"active": [0, 0, 0], "axis": "y"}]}, "missing field 'passive'"),
    ("empty", {"modules": []}, "empty structure"),
    ("two blocks in a cell", _two(active=[1, 0, 0], passive=[2, 0, 0]), "two blocks in cell [1, 0, 0]"),
    ("not adjacent", _one(passive=[2, 0, 0]), "blocks not adjacent"),
    ("axis parallel", _one(axis="x"), "axis parallel to the module"),
    ("lattice angle", _one(lattice_angles=[45, 0]), "lattice_angles[0]: 45 is not one of -90, 0, 90"),
    ("posture range", _one(posture=[0, 95]), "posture[1]: 95 deg is outside"),
    ("passive-passive", _two(active=[3, 0, 0], passive=[2, 0, 0]), None),
    (
        "active-active",
        {
            "modules": [
                {"name": "a", "active": [1, 0, 0], "passive": [0, 0, 0], "axis": "y"},
                {"name": "b", "active": [2, 0, 0], "passive": [3, 0, 0], "axis": "y"},
            ]
        },
        None,
    ),
    ("falls apart", _two(active=[5, 0, 0], passive=[6, 0, 0]), "structure falls apart: m1 not connected to m0"),
    (
        "touching on no connection surface",
        {
            "modules": [
                {**_one(axis="z")["modules"][0]},
                {"name": "m1", "active": [1, 1, 0], "passive": [2, 1, 0], "axis": "z"},
            ]
        },
        "m0.passive at [1, 0, 0] touches m1.active at [1, 1, 0] on none of m0.passive's connection surfaces",
    ),
    (
        "facing but not listed",
        {**_two(), "connections": []},
        "touches m1.active at [2, 0, 0] face to face, but 'connections' does not list",
    ),
    ("bad axis", _one(axis="w"), "axis: 'w' is not one of"),
    ("bad stated connection", {**_two(), "connections": [{"active": "m1", "passive": "m1"}]}, "no facing connection"),
]


@pytest.mark.parametrize("label,data,message", INVALID, ids=[i[0] for i in INVALID])
def test_invalid_configurations_are_refused_with_their_reason(label, data, message):
    with pytest.raises(ConfigurationError) as e:
        morphology.parse(data, "cfg")
    text = str(e.value)
    assert "\n" not in text
    if label == "active-active":
        assert "active-active mating faces" in text
    elif label == "passive-passive":
        assert "passive-passive mating faces" in text
    else:
        assert message in text, text


def test_malformed_json_names_line(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"modules": [\n  {"active": [0,0,0],}\n]}')
    with pytest.raises(ConfigurationError, match="not JSON .* at line 2"):
        morphology.load(str(p))


def test_posture_that_breaks_a_loop_is_refused():
    data = morphology.read("wheel")
    data["modules"][0]["posture"] = [0, 0]
    morph = morphology.parse(data, "wheel")
    with pytest.raises(ConfigurationError, match="breaks the closed loop"):
        mjcf.build_model(morph)


EXPECTED_CONNECTIONS = {
    "single": 0,
    "two_module": 1,
    "thread": 3,
    "four_legged": 8,
    "h_shaped": 8,
    "six_legged": 10,
    "wheel": 6,
    "four_legged_b": 4,
}


@pytest.mark.parametrize("name", PRESETS)
def test_connection_inference(name):
    morph = morphology.load(name)
    assert len(morph.connections) == EXPECTED_CONNECTIONS[name]
    if name == "two_module":
        assert [(c.active, c.passive) for c in morph.connections] == [(1, 0)]
    if name == "wheel":  # each module's passive block holds the next module's active block
        assert sorted((c.active, c.passive) for c in morph.connections) == sorted(((i + 1) % 6, i) for i in range(6))


def test_stated_connections_are_checked_and_used():
    data = {**_two(), "connections": [{"active": "m1", "passive": "m0"}]}
    assert len(morphology.parse(data).connections) == 1


def test_four_legged_follows_the_paper_numbering():
    morph = morphology.load("four_legged")
    m = mjcf.build_model(morph)
    d = mjcf.init_data(m)
    names = morph.joint_names()
    # CPGs 6 and 8 are joint 0 (active block) of modules 3 and 4, the front legs' base joints
    assert names[6] == f"{morph.modules[3].name}_j0" and names[8] == f"{morph.modules[4].name}_j0"
    com = d.subtree_com[1]
    for mi in (3, 4):
        base = d.xpos[m.body(f"{morph.modules[mi].name}_active").id]
        foot = d.xpos[m.body(f"{morph.modules[mi].name}_passive").id]
        assert base[0] > com[0] and foot[2] < base[2] - 0.03  # a front leg, hanging down
    half = {0, 10, 11, 2, 3, 8, 9, 16, 17}
    pairs = dict(morph.mirror)
    assert set(pairs) == half and set(pairs.values()) == set(range(18)) - half
    for i, j in morph.mirror:  # the mirror pairs lie on opposite sides (y), same place along x
        bi = d.xpos[m.jnt_bodyid[m.joint(names[i]).id]]
        bj = d.xpos[m.jnt_bodyid[m.joint(names[j]).id]]
        assert abs((bi[1] - com[1]) + (bj[1] - com[1])) < 0.07 or i == 0
    assert max(abs(a) for mm in morph.modules for a in mm.posture) <= 75.0


def test_export_is_plain_mujoco(tmp_path):
    xml = mjcf.build_xml(morphology.load("thread"))
    p = tmp_path / "m.xml"
    p.write_text(xml)
    m = mujoco.MjModel.from_xml_path(str(p))
    assert m.nkey == 1 and m.nu == 8


def test_preset_files_say_what_is_sourced():
    for name in PRESETS:
        data = json.loads(json.dumps(morphology.read(name)))
        assert data["notes"] and data["description"]


def _pairwise_distances(morph, root: str, angles) -> np.ndarray:
    mjm = mjcf.build_model(morph, settings.override(settings.defaults(), {"physics.root": root}))
    d = mujoco.MjData(mjm)
    for jn, a in zip(morph.joint_names(), angles, strict=True):
        d.qpos[mjm.joint(jn).qposadr[0]] = a
    mujoco.mj_kinematics(mjm, d)
    names = sorted(mjm.body(i).name for i in range(1, mjm.nbody))
    p = np.array([d.xpos[mjm.body(n).id] for n in names])
    return np.linalg.norm(p[:, None] - p[None], axis=-1)


@pytest.mark.parametrize("name", ["thread", "wheel"])
def test_rooting_the_tree_at_its_centre_keeps_the_robot_the_same(name):
    morph = morphology.load(name)
    assert tree.tree_root(morph, "first") == 0 and tree.tree_root(morph, "centre") == 3  # a path of 4 / 6 modules
    angles = np.random.default_rng(0).uniform(-1.0, 1.0, morph.num)  # same joint angles, other root body
    np.testing.assert_allclose(
        _pairwise_distances(morph, "centre", angles), _pairwise_distances(morph, "first", angles), atol=1e-12
    )


def test_structures_and_settings_presets_share_one_registry(tmp_path):
    from mtran_jax import settings
    from mtran_jax.errors import MtranError

    assert {"four_legged", "wheel", "two_module"} <= set(morphology.preset_names())
    morphology.STRUCTURES.register("my_pair", morphology.read("two_module") | {"name": "my_pair"})
    assert morphology.load("my_pair").num == 4 and "my_pair" in morphology.preset_names()
    with pytest.raises(MtranError, match="wheel: a shipped name"):
        morphology.STRUCTURES.register("wheel", {})
    settings.PRESETS.register("soft_motor", {"motor": {"stall_torque": 1.0}})
    assert settings.from_file("soft_motor")["motor"]["stall_torque"] == 1.0
    (tmp_path / "mine.json").write_text('{"cpg": {"k": 7.0}}')
    assert settings.from_file(str(tmp_path / "mine.json"))["cpg"]["k"] == 7.0  # else a path
    with pytest.raises(MtranError, match="no such file and no settings preset of that name .*soft_motor"):
        settings.from_file("soft_motr")
    (tmp_path / "typo.json").write_text('{"gaa": {}}')  # a misspelt, empty namespace is refused, not ignored
    with pytest.raises(MtranError, match=r"typo.json: unknown namespace 'gaa' \(known: cpg, episode, es"):
        settings.from_file(str(tmp_path / "typo.json"))


@hsettings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(["rigid", "module"])), min_size=0, max_size=40))
def test_the_trees_centre_is_the_block_of_least_height(parents):
    """A random tree (block i + 1 hangs from an earlier block, by a rigid or a module edge): the
    three-walk centre is the brute-force argmin of the height, first on a tie."""
    edges = [(p % (i + 1), i + 1, kind) for i, (p, kind) in enumerate(parents)]
    children, num = tree.adjacency(edges), len(parents) + 1
    brute = min(range(num), key=lambda n: (tree.height(children, n), n))
    assert tree.centre(children, num) == brute


def test_a_structure_far_from_the_origin_is_placed_by_its_own_cells_and_walks_as_at_the_origin(tmp_path):
    """Cells at 10^30 (6e28 m, where float64 cannot resolve a millimetre): the same model and the same
    episode, bitwise, as the structure at the origin (the cpu backend's single episode)."""
    import jax

    from mtran_jax.model import episode, genome
    from mtran_jax.robot import mjcf
    from mtran_jax.sim import simulate

    near = morphology.read("two_module")
    far = json.loads(json.dumps(near))
    for m in far["modules"]:
        for k in ("active", "passive"):
            m[k] = [m[k][0] + 10**30, m[k][1] - 7 * 10**29, m[k][2] + 10**30]
    cfg = settings.override(settings.defaults(), {"episode.seconds": 1.0})
    out = []
    for data in (near, far):
        morph = morphology.parse(data)
        mjm = mjcf.build_model(morph, cfg)
        g = jax.tree.map(lambda x: x[0], genome.population(jax.random.PRNGKey(3), 1, morph.num, cfg))
        metrics, _ = simulate.run(mjm, episode.make_episode(mjm, morph, cfg), g)
        out.append((mjm.body_pos.tolist(), [float(x) for x in metrics]))
    assert out[0] == out[1] and out[0][1][-1] == 1.0  # valid, and identical
