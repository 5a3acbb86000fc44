"""The body tree of a configuration: the spanning tree over its modules and connections (the loop
closures apart), the block it hangs from, its depth, and every block's pose on the lattice."""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import ConfigurationError
from .morphology import Morphology


def quat(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).ravel())
    return q


def frame(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rotation whose columns are x, y and x cross y."""
    return np.stack([x, y, np.cross(x, y)], axis=1).astype(float)


def spanning_tree(morph: Morphology):
    """Tree edges (module links first, then rigid connections) and loop closures."""
    parent = list(range(morph.num))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    edges, closures = [], []
    for m in range(len(morph.modules)):
        parent[find(2 * m)] = find(2 * m + 1)
        edges.append((2 * m, 2 * m + 1, "module"))
    for c in morph.connections:
        a, p = 2 * c.active, 2 * c.passive + 1
        if find(a) == find(p):
            closures.append((a, p))
        else:
            parent[find(a)] = find(p)
            edges.append((a, p, "rigid"))
    return edges, closures


SHIFT = 1024  # cells (61 m at the 60 mm pitch: float64 resolves 1e-14 m there)


def poses(morph: Morphology, pitch: float):
    """World pose (position, rotation) of every block node and link at the lattice pose. The cells are
    taken from an origin near the structure's own lowest cell (in exact integers, to a multiple of
    ``SHIFT`` cells toward zero: a structure near the origin keeps its place and its bitwise replays;
    one at cell 10^30, whose cells in float metres would not resolve a millimetre, sits near 0)."""
    low = [min(c[k] for m in morph.modules for c in (m.active, m.passive)) for k in range(3)]
    origin = [(abs(v) // SHIFT) * SHIFT * (1 if v > 0 else -1) for v in low]

    def at(cell) -> np.ndarray:
        return pitch * np.array([c - o for c, o in zip(cell, origin, strict=True)], float)

    blocks = {}
    for b in morph.blocks():
        i = 2 * b.module + b.joint
        blocks[i] = (at(b.cell), frame(np.array(b.end_normal, float), np.array(b.axis, float)))
    links = {}
    for m, mod in enumerate(morph.modules):
        e = np.subtract(mod.passive, mod.active).astype(float)
        links[m] = ((at(mod.active) + at(mod.passive)) / 2.0, frame(e, np.array(mod.axis, float)))
    return blocks, links


def relative(parent, child):
    (pp, pr), (cp, cr) = parent, child
    return pr.T @ (cp - pp), pr.T @ cr


def adjacency(edges) -> dict[int, list]:
    """Each block's tree neighbours, with the kind of edge ("module" or "rigid")."""
    children: dict[int, list] = {}
    for a, b, kind in edges:
        children.setdefault(a, []).append((b, kind))
        children.setdefault(b, []).append((a, kind))
    return children


def depths(children: dict[int, list], root: int) -> dict[int, int]:
    """Each block's depth in the body tree hung from block ``root`` (the root: 1): a rigid edge adds a
    block, a module edge its link and a block."""
    depth, todo = {root: 1}, [root]
    while todo:
        node = todo.pop()
        for other, kind in children.get(node, []):
            if other not in depth:
                depth[other] = depth[node] + (1 if kind == "rigid" else 2)
                todo.append(other)
    return depth


def height(children: dict[int, list], root: int) -> int:
    """Depth of the body tree hung from block ``root``."""
    return max(depths(children, root).values())


MAX_DEPTH = 490  # bodies in one chain from the root: tinyxml2 nests at most 500 elements (a margin for the MJCF)


def tree_root(morph: Morphology, where: str = "first") -> int:
    """The block the body tree hangs from: block 0 (``first``) or the spanning tree's centre, the
    block that makes the tree shallowest (``centre``; MJX loops over tree levels, so depth is its
    compile size and its sequential work per step)."""
    if where == "first":
        return 0
    return centre(adjacency(spanning_tree(morph)[0]), morph.num)


def centre(children: dict[int, list], num: int) -> int:
    """The block of the lowest ``height`` (the first on a tie). In a tree a block's farthest block is an
    end of a longest path (u, v), so its height is the larger of its depths from u and v: three walks,
    not one per block."""
    d0 = depths(children, 0)
    du = depths(children, max(d0, key=lambda n: (d0[n], -n)))
    dv = depths(children, max(du, key=lambda n: (du[n], -n)))
    return min(range(num), key=lambda n: (max(du[n], dv[n]), n))


MJX_DEEP = 20  # bodies from the root beyond which MJX's first compile is said to take long (the presets: 3-15)


def mjx_depth_note(morph: Morphology, how: str) -> str | None:
    """A line for a run on MJX's jax impl of a deep body tree: it traces every level of the tree, so its
    compile grows with the depth (MuJoCo C and Warp run the levels, they do not compile them)."""
    children = adjacency(spanning_tree(morph)[0])
    depth = height(children, tree_root(morph, how))
    if depth <= MJX_DEEP:
        return None
    centre = height(children, tree_root(morph, "centre"))
    hint = f"; --set physics.root=centre: {centre} deep" if centre < depth else ""
    return (
        f"note: {morph.name}'s body tree is {depth} bodies deep: mjx compiles every level, so each of its compiles "
        f"takes minutes (warp and cpu do not{hint})"
    )


def check_depth(morph: Morphology, root: int, how: str) -> None:
    """Refuse a body tree deeper than MuJoCo's XML parser nests (with the depth the centre root gives)."""
    depth = height(adjacency(spanning_tree(morph)[0]), root)
    if depth > MAX_DEPTH:
        centre = height(adjacency(spanning_tree(morph)[0]), tree_root(morph, "centre"))
        hint = f"; --set physics.root=centre makes it {centre}" if centre < depth and how != "centre" else ""
        raise ConfigurationError(
            f"{morph.name}: its body tree is {depth} bodies deep from its root, over the {MAX_DEPTH} that MuJoCo's "
            f"XML parser nests{hint}"
        )
