"""Morphology -> MJCF text (host only, no JAX).

Every block is its own body. The kinematic tree runs block -> hinge -> link -> hinge ->
block; a block rigidly connected to another is its jointless child (no extra degrees of
freedom); a connection that would close a loop becomes a weld equality. Bodies are laid
out in the lattice pose (joint ``ref`` = lattice angle), the posture is the ``init``
keyframe, and the robot is lifted so that its lowest point rests on the ground.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from ..errors import ConfigurationError
from ..settings import Typed, defaults
from . import motor
from .morphology import Morphology
from .tree import adjacency, check_depth, poses, quat, relative, spanning_tree, tree_root

# Terrain friction (sliding) and heights: our choices, stated in README. The ground has geom
# priority 1, so its friction is the contact's (MuJoCo would otherwise take the larger).
TERRAIN_FRICTION = {"normal": 1.0, "sticky": 2.0, "slippery": 0.2}
UNEVEN_HEIGHT = (0.005, 0.02)  # m, bump heights drawn uniformly
SLOPE_DEG = 5.0
LOOP_TOLERANCE = (1e-3, math.radians(1.0))  # weld residual: 1 mm, 1 degree


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def _d_shape(h: float, segments: int = 12) -> np.ndarray:
    """Vertices of a block: the outer half of a cube (x in [0, h]) plus a half cylinder
    of radius h on the joint axis (y), on the inner side (x <= 0)."""
    pts = []
    for y in (-h, h):
        pts += [(h, y, h), (h, y, -h)]
        for k in range(segments + 1):
            phi = math.pi * k / segments
            pts.append((-h * math.sin(phi), y, h * math.cos(phi)))
    return np.array(pts)


class _Writer:
    def __init__(self, morph: Morphology, t: Typed):
        self.morph, self.cfg = morph, t
        mod, mot, phy = t.module, t.motor, t.physics
        self.pitch = mod.pitch
        self.h = mod.pitch / 2 - mod.shrink
        self.blocks, self.links = poses(morph, self.pitch)
        self.edges, self.closures = spanning_tree(morph)
        self.children = adjacency(self.edges)
        self.mod, self.mot, self.phy = mod, mot, phy
        self.lines: list[str] = []
        self.visited: set[int] = set()
        self.sites: list[str] = []
        self.inputs = t.sensor_inputs

    def name(self, node: int) -> str:
        return self.morph.body_names()[node]

    def joint(self, node: int, pos, axis, indent: str) -> None:
        jn = self.morph.joint_names()[node]
        lat = self.morph.lattice_rad()[node]
        self.lines.append(
            f'{indent}<joint name="{jn}" type="hinge" pos="{_fmt(pos)}" axis="{_fmt(axis)}" '
            f'ref="{lat:.9g}" range="{-math.pi / 2:.9g} {math.pi / 2:.9g}" limited="true" '
            f'armature="{self.mot.armature:.6g}" damping="{self.mot.damping:.6g}" '
            f'frictionloss="{self.mot.frictionloss:.6g}"/>'
        )

    def block_geoms(self, node: int, indent: str) -> None:
        mass = self.mod.mass_active if node % 2 == 0 else self.mod.mass_passive
        h = self.h
        xc = (2 * h / 3) / (4 + math.pi)  # centroid of the D shape along its end normal
        inert = mass * (2.0 / 3.0) * (self.pitch / 2) ** 2  # a solid cube of the cell
        rgba = "0.85 0.35 0.2 1" if node % 2 == 0 else "0.25 0.45 0.85 1"
        L = self.lines
        L.append(f'{indent}<inertial pos="{xc:.6g} 0 0" mass="{mass:.6g}" diaginertia="{_fmt([inert] * 3)}"/>')
        if self.phy.collision == "mesh":
            L.append(f'{indent}<geom name="{self.name(node)}" class="block" type="mesh" mesh="block" rgba="{rgba}"/>')
        else:
            L.append(
                f'{indent}<geom name="{self.name(node)}" class="block" type="box" size="{_fmt([h] * 3)}" '
                f'rgba="{rgba}" group="3"/>'
            )
            L.append(f'{indent}<geom class="visual" type="mesh" mesh="block" rgba="{rgba}"/>')

    def body(self, node: int, parent_pose, indent: str, via: str | None, from_node: int | None) -> None:
        self.visited.add(node)
        pose = self.blocks[node]
        pos, rot = relative(parent_pose, pose) if parent_pose is not None else (pose[0], pose[1])
        L = self.lines
        L.append(f'{indent}<body name="{self.name(node)}" pos="{_fmt(pos)}" quat="{_fmt(quat(rot))}">')
        ind = indent + "  "
        if parent_pose is None:
            L.append(f'{ind}<freejoint name="root"/>')
        elif via == "module":
            self.joint(node, [0, 0, 0], [0, 1, 0], ind)  # the block turns about +a against its link
        elif via == "rigid":
            face = (pose[1].T @ (self.blocks[from_node][0] - pose[0])) / 2
            sname = f"conn_{self.name(from_node)}_{self.name(node)}"
            L.append(f'{ind}<site name="{sname}" pos="{_fmt(face)}" size="0.004"/>')
            self.sites.append(sname)
        if "gyro" in self.inputs:  # where the block's rate gyro sits (the block's own frame)
            L.append(f'{ind}<site name="{self.name(node)}_imu" size="0.002"/>')
        self.block_geoms(node, ind)
        for other, kind in self.children.get(node, []):
            if other in self.visited:
                continue
            if kind == "rigid":
                self.body(other, pose, ind, "rigid", node)
            else:
                self.link(node, other, pose, ind)
        L.append(f"{indent}</body>")

    def link(self, node: int, other: int, pose, indent: str) -> None:
        m = node // 2
        lpose = self.links[m]
        pos, rot = relative(pose, lpose)
        L = self.lines
        L.append(f'{indent}<body name="{self.morph.modules[m].name}_link" pos="{_fmt(pos)}" quat="{_fmt(quat(rot))}">')
        ind = indent + "  "
        axis_pt = lpose[1].T @ (pose[0] - lpose[0])
        self.joint(node, axis_pt, [0, -1, 0], ind)  # link turns about -a: the block turns +a
        mass = self.mod.mass_link
        p = self.pitch
        sx, sy, sz = p, 0.4 * p, 0.24 * p  # the link as a solid box between the axes
        inert = [mass * (sy**2 + sz**2) / 12, mass * (sx**2 + sz**2) / 12, mass * (sx**2 + sy**2) / 12]
        L.append(f'{ind}<inertial pos="0 0 0" mass="{mass:.6g}" diaginertia="{_fmt(inert)}"/>')
        L.append(
            f'{ind}<geom class="visual" type="box" size="{_fmt([0.5 * p, 0.2 * p, 0.12 * p])}" '
            'rgba="0.15 0.15 0.15 1"/>'
        )
        self.visited.add(-1 - m)
        self.body(other, lpose, ind, "module", node)
        L.append(f"{indent}</body>")


def _terrain(cfg: Typed) -> list[str]:
    phy = cfg.physics
    terrain = phy.terrain
    fr = TERRAIN_FRICTION.get(terrain, 1.0) * phy.friction
    fric = f"{fr:.6g} 0.005 0.0001"
    if terrain in ("slope_up", "slope_down"):
        ang = math.radians(SLOPE_DEG) * (1 if terrain == "slope_up" else -1)
        q = [math.cos(-ang / 2), 0, math.sin(-ang / 2), 0]  # up-slope along +x
        return [f'<geom name="floor" class="ground" type="plane" size="0 0 0.05" quat="{_fmt(q)}" friction="{fric}"/>']
    out = [f'<geom name="floor" class="ground" type="plane" size="0 0 0.05" friction="{fric}"/>']
    if terrain == "uneven":
        rng = np.random.default_rng(phy.terrain_seed)
        k = 0
        for ix in range(-12, 13):
            for iy in range(-12, 13):
                x, y = 0.1 * ix, 0.1 * iy
                if math.hypot(x, y) < 0.35:  # clear ground where the robot starts
                    continue
                hz = rng.uniform(*UNEVEN_HEIGHT)
                out.append(
                    f'<geom name="bump{k}" class="ground" type="box" pos="{_fmt([x, y, hz / 2])}" '
                    f'size="0.04 0.04 {hz / 2:.6g}" friction="{fric}"/>'
                )
                k += 1
    return out


def _parts(morph: Morphology, w: _Writer, mot, root: int, connection_sensors: bool) -> tuple[list, list, list, list]:
    """(actuators, contact excludes, loop welds, sensors) as MJCF lines."""
    (gain, bias), lim = motor.actuator(mot.stall_torque, mot.no_load_speed), mot.ctrl_limit
    actuators = [
        f'    <general name="{jn}" joint="{jn}" gaintype="fixed" gainprm="{gain:.6g}" biastype="affine" '
        f'biasprm="0 0 {bias:.9g}" ctrllimited="true" ctrlrange="{-lim:.6g} {lim:.6g}"/>'
        for jn in morph.joint_names()
    ]
    excludes = [
        f'    <exclude body1="{w.name(2 * m)}" body2="{w.name(2 * m + 1)}"/>' for m in range(len(morph.modules))
    ]
    equality = []
    for a, p in w.closures:
        equality.append(f'    <weld name="loop_{w.name(a)}_{w.name(p)}" body1="{w.name(a)}" body2="{w.name(p)}"/>')
        excludes.append(f'    <exclude body1="{w.name(a)}" body2="{w.name(p)}"/>')
    sensors = [f'    <subtreecom name="com" body="{w.name(root)}"/>']
    # the motor torque the loss integrates (the motor law is written once: the actuator above)
    sensors += [f'    <actuatorfrc name="{jn}_force" actuator="{jn}"/>' for jn in morph.joint_names()]
    sensors += _block_sensors(w)
    for s in w.sites if connection_sensors else []:
        sensors += [f'    <force name="{s}_force" site="{s}"/>', f'    <torque name="{s}_torque" site="{s}"/>']
    return actuators, excludes, equality, sensors


def _block_sensors(w: _Writer) -> list[str]:
    """What each CPG feels of its own block (``sensory.inputs``; ours, not the paper's): ``attitude``, the
    world's up direction in the block's frame (a resting accelerometer's reading, normalised), and
    ``gyro``, the block's angular velocity in its frame."""
    out = []
    for node in range(w.morph.num):  # CPG order: block ``node`` is the one joint ``node`` turns
        b = w.name(node)
        if "attitude" in w.inputs:
            out.append(
                f'    <framezaxis name="{b}_attitude" objtype="xbody" objname="world" reftype="xbody" refname="{b}"/>'
            )
        if "gyro" in w.inputs:
            out.append(f'    <gyro name="{b}_gyro" site="{b}_imu"/>')
    return out


def _head(phy, robot_mask, verts) -> list[str]:
    """The MJCF from the model tag to the open worldbody: options, defaults, assets, light."""
    integ = {"euler": "Euler", "implicitfast": "implicitfast", "rk4": "RK4", "implicit": "implicit"}[phy.integrator]
    solver = {"newton": "Newton", "cg": "CG"}[phy.solver]
    return [
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{phy.timestep:.6g}" integrator="{integ}" solver="{solver}" '
        f'iterations="{phy.iterations}" ls_iterations="{phy.ls_iterations}" cone="pyramidal"/>',
        '  <visual><global offwidth="640" offheight="480"/></visual>',
        "  <default>",
        f'    <geom contype="{robot_mask[0]}" conaffinity="{robot_mask[1]}" condim="3" friction="1 0.005 0.0001"/>',
        '    <default class="block"><geom group="1"/></default>',
        '    <default class="visual"><geom contype="0" conaffinity="0" group="2" mass="0"/></default>',
        '    <default class="ground">'
        '<geom contype="1" conaffinity="2" condim="3" priority="1" rgba="0.82 0.82 0.78 1"/></default>',
        "  </default>",
        "  <asset>",
        f'    <mesh name="block" vertex="{_fmt(verts)}"/>',
        '    <texture name="grid" type="2d" builtin="checker" rgb1=".85 .85 .82" rgb2=".75 .75 .72" '
        'width="300" height="300"/>',
        '    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>',
        "  </asset>",
        "  <worldbody>",
        '    <light pos="0 -1 3" dir="0 0.3 -1" directional="true"/>',
    ]


def build_xml(
    morph: Morphology, cfg: Typed | None = None, lift: float | None = None, connection_sensors: bool = True
) -> str:
    """The MJCF text of a configuration.

    ``lift``: None rests the robot on the ground in its posture (an ``init`` keyframe).
    ``connection_sensors``: a force and a torque sensor at every rigid connection (analysis;
    the evaluators leave them out, they cost a post-constraint pass each step).
    The first sensor is always ``com``, the robot's centre of mass.
    """
    cfg = cfg or defaults()
    w = _Writer(morph, cfg)
    phy = cfg.physics
    root = tree_root(morph, phy.root)
    check_depth(morph, root, phy.root)
    w.body(root, None, "    ", None, None)
    if len(w.visited) != morph.num + len(morph.modules):
        raise ConfigurationError(f"{morph.name}: structure falls apart (tree did not reach every block)")
    actuators, excludes, equality, sensors = _parts(morph, w, cfg.motor, root, connection_sensors)
    xml = [f"<mujoco model={quoteattr(morph.name)}>"]
    xml += _head(phy, (3, 3) if phy.module_collision else (2, 1), _d_shape(w.h))
    xml += [*("    " + t for t in _terrain(cfg)), *w.lines, "  </worldbody>"]
    xml += ["  <contact>", *excludes, "  </contact>"]
    if equality:
        xml += ["  <equality>", *equality, "  </equality>"]
    xml += ["  <actuator>", *actuators, "  </actuator>"]
    xml += ["  <sensor>", *sensors, "  </sensor>", "</mujoco>"]
    text = "\n".join(xml)
    text = text.replace('<geom name="floor" class="ground"', '<geom name="floor" class="ground" material="grid"', 1)
    if lift is None:
        text = _rest_on_ground(text, morph)
    return text


def _lowest_point(m: mujoco.MjModel, d: mujoco.MjData) -> float:
    low = math.inf
    for g in range(m.ngeom):
        if (m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0) or m.geom_bodyid[g] == 0:
            continue
        pos, rot = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            mid = m.geom_dataid[g]
            v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
            low = min(low, float((pos + v @ rot.T)[:, 2].min()))
        else:  # box
            low = min(low, float(pos[2] - np.abs(rot[2, :]) @ m.geom_size[g]))
    return low


def posture_qpos(m: mujoco.MjModel, morph: Morphology) -> np.ndarray:
    """qpos with the root at its model pose and every joint at the posture."""
    q = m.qpos0.copy()
    for i, jn in enumerate(morph.joint_names()):
        q[m.jnt_qposadr[m.joint(jn).id]] = morph.posture_rad()[i]
    return q


def _rest_on_ground(text: str, morph: Morphology) -> str:
    m = mujoco.MjModel.from_xml_string(text)
    d = mujoco.MjData(m)
    d.qpos[:] = posture_qpos(m, morph)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    low = _lowest_point(m, d)
    com = d.subtree_com[1]
    q = d.qpos.copy()
    q[0:3] -= [com[0], com[1], low]
    mid = f'    <key name="init" qpos="{_fmt(q)}"/>'
    return text.replace("  <actuator>", f"  <keyframe>\n{mid}\n  </keyframe>\n  <actuator>", 1)


def build_model(morph: Morphology, cfg: Typed | None = None, connection_sensors: bool = True) -> mujoco.MjModel:
    """Compiled MjModel of the configuration; checks closed loops close in the posture."""
    m = mujoco.MjModel.from_xml_string(build_xml(morph, cfg, connection_sensors=connection_sensors))
    check_loops(m, morph)
    return m


def init_data(m: mujoco.MjModel) -> mujoco.MjData:
    """MjData at the ``init`` keyframe (posture, resting on the ground)."""
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("init").id)
    mujoco.mj_forward(m, d)
    return d


def loop_residuals(m: mujoco.MjModel, d: mujoco.MjData) -> list[tuple[str, float, float]]:
    """(weld name, position residual m, angle residual rad) of every loop closure."""
    out = []
    for e in range(m.neq):
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_WELD:
            continue
        b1, b2 = m.eq_obj1id[e], m.eq_obj2id[e]
        rel = m.eq_data[e, 3:6]  # body2 position in body1's frame at qpos0
        relq = m.eq_data[e, 6:10]
        r1 = d.xmat[b1].reshape(3, 3)
        pos_err = float(np.linalg.norm(d.xpos[b1] + r1 @ rel - d.xpos[b2]))
        q_target = np.zeros(4)
        mujoco.mju_mulQuat(q_target, d.xquat[b1], relq)
        dot = abs(float(np.dot(q_target, d.xquat[b2])))
        out.append((m.eq(e).name, pos_err, 2 * math.acos(min(1.0, dot))))
    return out


def check_loops(m: mujoco.MjModel, morph: Morphology) -> None:
    d = init_data(m)
    for name, dp, da in loop_residuals(m, d):
        if dp > LOOP_TOLERANCE[0] or da > LOOP_TOLERANCE[1]:
            raise ConfigurationError(
                f"{morph.name}: the posture breaks the closed loop {name} (residual {dp * 1000:.1f} mm, "
                f"{math.degrees(da):.1f} deg; tolerance 1 mm, 1 deg)"
            )
