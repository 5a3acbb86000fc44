"""Writes the preset configurations (mtran_jax/presets/*.json) from their lattice layouts.

How each of the paper's Fig. 6 configurations was reconstructed is stated in each file's
"notes" (facts sourced from the paper, and our guesses; docs/model.md gives the reasons).
Leg bend signs are chosen here by forward kinematics so that every leg hangs down.
Run: python experiments/make_presets.py
"""

import itertools
import json
from pathlib import Path

import mujoco

from mtran_jax.cli import Parser, script
from mtran_jax.robot import mjcf, morphology

OUT = Path(__file__).resolve().parents[1] / "mtran_jax" / "presets"


def mod(name, a, p, axis, lattice=(0, 0), posture=None):
    d = {"name": name, "active": list(a), "passive": list(p), "axis": axis}
    if any(lattice):
        d["lattice_angles"] = list(lattice)
    d["posture"] = list(posture if posture is not None else lattice)
    return d


def write(name, description, notes, modules, mirror=None):
    data = {"name": name, "description": description, "notes": notes, "modules": modules}
    if mirror:
        data["mirror"] = mirror
    morphology.parse(data, name)
    (OUT / f"{name}.json").write_text(json.dumps(data, indent=1) + "\n")


def hang_legs(name, modules, legs, body_bends=()):
    """Chooses the sign of each leg bend so that the leg's outer block ends lowest."""
    best = None
    for signs in itertools.product((1, -1), repeat=len(legs)):
        mods = json.loads(json.dumps(modules))
        for (mi, j, deg), s in zip(legs, signs, strict=True):
            mods[mi]["posture"][j] = s * deg
        for mi, j, deg, leg in body_bends:
            k = [x[0] for x in legs].index(leg)
            mods[mi]["posture"][j] = signs[k] * deg
        morph = morphology.parse({"name": name, "modules": mods}, name)
        m = mujoco.MjModel.from_xml_string(mjcf.build_xml(morph, lift=0.5))
        d = mujoco.MjData(m)
        d.qpos[:] = mjcf.posture_qpos(m, morph)
        mujoco.mj_kinematics(m, d)
        z = 0.0
        for mi, j, _ in legs:
            foot = f"{mods[mi]['name']}_{'passive' if j == 0 else 'active'}"
            body = f"{mods[mi]['name']}_{'active' if j == 0 else 'passive'}"
            z += d.xpos[m.body(foot).id][2] - d.xpos[m.body(body).id][2]
        if best is None or z < best[0]:
            best = (z, mods)
    return best[1]


def quadruped(posture: bool, body_bend: int = 15):
    # Left chain y=0, x=0..7 (active at even x); right chain y=3, x=-1..6 (shifted one
    # cell, as the checkerboard requires for a centre module joining them at x=4).
    L = [(0, 1), (2, 3), (4, 5), (6, 7)]  # rear leg, rear body, front body, front leg
    R = [(-1, 0), (1, 2), (3, 4), (5, 6)]
    cell = lambda x, y: (x, y, 0)  # noqa: E731
    ms = [mod("C", cell(4, 2), cell(4, 1), "x")]  # 0: centre, joins the front bodies
    ms.append(mod("LFB", cell(*L[2][:1], 0), cell(L[2][1], 0), "y"))  # 1
    ms.append(mod("RFB", cell(R[2][0], 3), cell(R[2][1], 3), "y"))  # 2
    ms.append(mod("RFL", cell(R[3][0], 3), cell(R[3][1], 3), "y"))  # 3 front leg, base = j0
    ms.append(mod("LFL", cell(L[3][0], 0), cell(L[3][1], 0), "y"))  # 4 front leg, base = j0
    ms.append(mod("LRB", cell(L[1][0], 0), cell(L[1][1], 0), "y"))  # 5
    ms.append(mod("RRB", cell(R[1][0], 3), cell(R[1][1], 3), "y"))  # 6
    ms.append(mod("RRL", cell(R[0][0], 3), cell(R[0][1], 3), "y"))  # 7 rear leg, base = j1
    ms.append(mod("LRL", cell(L[0][0], 0), cell(L[0][1], 0), "y"))  # 8 rear leg, base = j1
    if posture:
        legs = [(3, 0, 75), (4, 0, 75), (7, 1, 75), (8, 1, 75)]
        # the body block that carries each leg turns 15 deg more, so each leg hangs plumb
        bends = [(2, 1, body_bend, 3), (1, 1, body_bend, 4), (6, 0, body_bend, 7), (5, 0, body_bend, 8)]
        ms = hang_legs("four_legged", ms, legs, bends)
    return ms


# mirror map of the four-legged structure: C j0<->j1, left module <-> right module
QUAD_MIRROR = [[0, 1], [2, 4], [3, 5], [8, 6], [9, 7], [10, 12], [11, 13], [16, 14], [17, 15]]

QUAD_NOTES = (
    "Sourced (paper): 9 modules, 18 CPGs; (a) walks, (b) has the same connections with a flat "
    "posture; CPGs 6 and 8 are the base joints of the two front legs; the half "
    "{0,10,11,2,3,8,9,16,17} mirrors onto the other nine CPGs. Guessed: "
    "two 4-module chains along x joined by one transverse centre module C at the front bodies; "
    "the right chain is shifted one cell back so that polarity alternates (checkerboard); legs "
    "are the chain end modules, the leg base joint turned 75 deg and the body block that carries "
    "it 15 deg, so each leg hangs plumb with every nominal angle 15 deg inside the limits."
)


def main(argv=None):
    Parser(description=__doc__.splitlines()[0]).parse_args(argv)  # no options: a typo is refused
    OUT.mkdir(exist_ok=True)
    write(
        "single",
        "One module lying flat (tests, Fig. 5 stand-alone CPG).",
        "Test structure.",
        [mod("m0", (0, 0, 0), (1, 0, 0), "y")],
    )
    write(
        "two_module",
        "Two modules in a line, as in the paper's Fig. 5 (Case III).",
        "Sourced: Fig. 5 shows two modules end to end. Guessed: both flat, axes parallel and transverse.",
        [mod("m0", (0, 0, 0), (1, 0, 0), "y"), mod("m1", (2, 0, 0), (3, 0, 0), "y")],
    )
    write(
        "thread",
        "(e) Thread: four modules end to end, flat (caterpillar motion).",
        "Sourced: caterpillar-like motion, 1.23 Hz, 7.9 cm/s. Guessed: 4 modules, flat, axes transverse.",
        [mod(f"m{i}", (2 * i, 0, 0), (2 * i + 1, 0, 0), "y") for i in range(4)],
    )
    write(
        "four_legged",
        "(a) Four-legged walker: 9 modules, 18 CPGs, legs down.",
        QUAD_NOTES,
        quadruped(True),
        QUAD_MIRROR,
    )
    write(
        "h_shaped",
        "(b) H-shaped: the connections of (a), flat posture (wave-like motion).",
        QUAD_NOTES,
        quadruped(False),
        QUAD_MIRROR,
    )
    six = quadruped(True, body_bend=0)  # six legs splay 15 deg: the body joints carry less
    # middle legs on the outer side faces of the rear body modules (x=3 left, x=2 right)
    six.append(mod("LML", (3, -1, 0), (3, -2, 0), "x"))
    six.append(mod("RML", (2, 4, 0), (2, 5, 0), "x"))
    six = hang_legs("six_legged", six, [(9, 0, 75), (10, 0, 75)])
    write(
        "six_legged",
        "(c) Six-legged: the four-legged structure plus two middle legs (11 modules).",
        "Sourced: six short legs, the slowest cycle (1.06 Hz), 19 cm/s. Guessed: (a) plus one "
        "module hanging from the outer side face of each rear body module; legs turned 75 deg and "
        "splayed 15 deg (no body bend), so that no motor is loaded past its 1.9 N m at rest.",
        six,
    )
    ring = [(0, 0), (1, 0), (2, 0), (3, 0), (3, 1), (3, 2), (3, 3), (2, 3), (1, 3), (0, 3), (0, 2), (0, 1)]
    corner = {(0, 0): 90, (3, 0): -90, (3, 3): 90, (0, 3): -90}
    wheel = []
    for i in range(6):
        (ax, az), (px, pz) = ring[2 * i], ring[2 * i + 1]
        lat = (corner.get((ax, az), 0), corner.get((px, pz), 0))
        wheel.append(mod(f"m{i}", (ax, 0, az), (px, 0, pz), "y", lat, (30, -30)))
    write(
        "wheel",
        "(d) Wheel: a closed loop of 6 modules standing upright, a regular 12-gon.",
        "Sourced: a closed loop that rolls, best fitness, 1.27 Hz, 49.3 cm/s. Guessed: 6 modules "
        "end to end; lattice layout the perimeter of a 4x4 square (corners at 90 deg); posture "
        "the regular 12-gon, every joint 30 deg.",
        wheel,
    )
    # legs hang straight down from the four axis-normal side faces of the centre blocks;
    # a leg's axis is parallel to the centre's, so it swings fore and aft
    spider = [
        mod("C", (0, 0, 0), (1, 0, 0), "y"),
        mod("L0", (0, 1, -1), (0, 1, 0), "y"),
        mod("L1", (0, -1, -1), (0, -1, 0), "y"),
        mod("L2", (1, 1, 0), (1, 1, -1), "y"),
        mod("L3", (1, -1, 0), (1, -1, -1), "y"),
    ]
    write(
        "four_legged_b",
        "(f) Another four-legged: a centre module with four one-module legs (5 modules).",
        "Sourced: another four-legged configuration, 1.21 Hz, 6.7 cm/s. Guessed: one centre module, "
        "a one-module leg hanging straight down from each axis-normal side face of its blocks, "
        "axes parallel to the centre's (legs swing fore and aft).",
        spider,
    )


if __name__ == "__main__":
    script(main)
