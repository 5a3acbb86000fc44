"""Module configurations: the lattice description, its validation, connection inference.

A configuration places M-TRAN II modules in the 60 mm cubic lattice. Each module names
the cells of its active and passive blocks, its joint-axis direction, the lattice angles
of its two joints (each in {-90, 0, 90}: how each block is turned in the lattice) and its
posture (the initial joint angles, any value in [-90, 90]). Connections are inferred from
the lattice: two blocks of different modules in adjacent cells connect where connection
surfaces face each other (active mates only with passive). A file may also list them.

Conventions (ours, documented in README): joint angle = rotation of the block relative to
the link about the module's axis ``a`` (right hand); at 0 the module is straight; a
block's end face points away from the link (active: -e, passive: +e, with e the unit
vector from the active cell to the passive cell), turned by the joint angle about ``a``.
CPG index = 2*module + joint, joint 0 being the active block's.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigurationError
from ..registry import Registry

_TOP_KEYS = {"name", "description", "modules", "connections", "notes", "mirror"}
_MODULE_KEYS = {"name", "active", "passive", "axis", "lattice_angles", "posture"}
# "x", "+x", "-x", ... "-z": the unit vectors of the lattice's axes
_AXES = {s + k: tuple((-1 if s == "-" else 1) * int(k == c) for c in "xyz") for k in "xyz" for s in ("", "+", "-")}


@dataclasses.dataclass(frozen=True)
class Module:
    name: str
    active: tuple[int, int, int]
    passive: tuple[int, int, int]
    axis: tuple[int, int, int]
    lattice_angles: tuple[int, int]  # degrees, joint 0 (active), joint 1 (passive)
    posture: tuple[float, float]  # degrees


@dataclasses.dataclass(frozen=True)
class Block:
    """One block in the lattice: ``kind`` is 'active' or 'passive'."""

    module: int
    kind: str
    cell: tuple[int, int, int]
    end_normal: tuple[int, int, int]  # outward normal of the end face (lattice pose)
    axis: tuple[int, int, int]

    @property
    def joint(self) -> int:
        return 0 if self.kind == "active" else 1

    def surfaces(self) -> tuple[tuple[int, int, int], ...]:
        """Outward normals of the three connection surfaces."""
        a = self.axis
        return (self.end_normal, a, (-a[0], -a[1], -a[2]))


@dataclasses.dataclass(frozen=True)
class Connection:
    """A rigid connection: block ``active`` of one module to block ``passive`` of another."""

    active: int  # module index of the active block
    passive: int  # module index of the passive block


@dataclasses.dataclass(frozen=True)
class Morphology:
    name: str
    description: str
    modules: tuple[Module, ...]
    connections: tuple[Connection, ...]
    mirror: tuple[tuple[int, int], ...] = ()
    notes: str = ""

    @property
    def num(self) -> int:
        """Number of CPGs (= joints), twice the number of modules."""
        return 2 * len(self.modules)

    def block(self, module: int, kind: str) -> Block:
        m = self.modules[module]
        return _block(module, m, kind)

    def blocks(self) -> list[Block]:
        return [self.block(i, k) for i in range(len(self.modules)) for k in ("active", "passive")]

    def body_names(self) -> list[str]:
        """The MJCF body of each block, in CPG order: block ``i`` is the one joint ``i`` turns."""
        return [f"{m.name}_{k}" for m in self.modules for k in ("active", "passive")]

    def joint_names(self) -> list[str]:
        return [f"{m.name}_j{j}" for m in self.modules for j in (0, 1)]

    def posture_rad(self) -> np.ndarray:
        return np.deg2rad(np.array([a for m in self.modules for a in m.posture], float))

    def lattice_rad(self) -> np.ndarray:
        return np.deg2rad(np.array([a for m in self.modules for a in m.lattice_angles], float))

    def to_data(self) -> dict:
        """The configuration as JSON data (``parse`` of it gives this Morphology again)."""
        mods = [
            {"name": m.name, "active": list(m.active), "passive": list(m.passive), "axis": list(m.axis),
             "lattice_angles": list(m.lattice_angles), "posture": list(m.posture)}
            for m in self.modules
        ]  # fmt: skip
        conns = [
            {"active": self.modules[c.active].name, "passive": self.modules[c.passive].name} for c in self.connections
        ]
        doc = {"name": self.name, "description": self.description, "notes": self.notes, "modules": mods}
        return doc | {"connections": conns} | ({"mirror": [list(p) for p in self.mirror]} if self.mirror else {})


def _rot90(axis: tuple[int, int, int], deg: int, v: tuple[int, int, int]) -> tuple[int, ...]:
    """Rotates lattice vector v about lattice axis by deg in {-90, 0, 90} (exact integers)."""
    if deg == 0:
        return tuple(v)
    a, v_ = np.array(axis), np.array(v)
    s = 1 if deg > 0 else -1
    out = (a @ v_) * a + s * np.cross(a, v_)  # Rodrigues with cos = 0, sin = +-1
    return tuple(int(x) for x in out)


def _block(index: int, m: Module, kind: str) -> Block:
    e = tuple(p - q for p, q in zip(m.passive, m.active, strict=True))
    if kind == "active":
        outward, deg, cell = tuple(-x for x in e), m.lattice_angles[0], m.active
    else:
        outward, deg, cell = e, m.lattice_angles[1], m.passive
    return Block(index, kind, cell, _rot90(m.axis, deg, outward), m.axis)


def _err(where: str, what: str) -> ConfigurationError:
    return ConfigurationError(f"{where}: {what}")


def _cell(where: str, v: Any) -> tuple[int, int, int]:
    if (
        not isinstance(v, list | tuple)
        or len(v) != 3
        or not all(isinstance(x, int) and not isinstance(x, bool) for x in v)
    ):
        raise _err(where, f"expected a cell of three integers, got {v!r}")
    return tuple(v)


def _pair(where: str, v: Any) -> tuple[float, float]:
    if (
        not isinstance(v, list | tuple)
        or len(v) != 2
        or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
    ):
        raise _err(where, f"expected two angles in degrees, got {v!r}")
    return (v[0], v[1])


def _parse_module(i: int, d: Any) -> Module:
    where = f"module {i}"
    if not isinstance(d, dict):
        raise _err(where, f"expected an object, got {type(d).__name__}")
    where = f"module {i} ({d.get('name', '?')})" if "name" in d else where
    unknown = set(d) - _MODULE_KEYS
    if unknown:
        raise _err(where, f"unknown key {sorted(unknown)[0]!r} (known: {', '.join(sorted(_MODULE_KEYS))})")
    for key in ("active", "passive", "axis"):
        if key not in d:
            raise _err(where, f"missing field {key!r}")
    name = d.get("name", f"m{i}")
    if not isinstance(name, str) or not name or not name.replace("_", "").isalnum():
        raise _err(where, f"name must be letters, digits and '_', got {name!r}")
    active, passive = _cell(f"{where} active", d["active"]), _cell(f"{where} passive", d["passive"])
    axis_v = d["axis"]
    if isinstance(axis_v, str):
        if axis_v not in _AXES:
            raise _err(f"{where} axis", f"{axis_v!r} is not one of x, y, z, -x, -y, -z")
        axis = _AXES[axis_v]
    else:
        axis = _cell(f"{where} axis", axis_v)
        if sorted(abs(x) for x in axis) != [0, 0, 1]:
            raise _err(f"{where} axis", f"must be a lattice direction like [0, 1, 0], got {list(axis)}")
    e = np.subtract(passive, active)
    if int(np.abs(e).sum()) != 1:
        raise _err(where, f"blocks not adjacent: active {list(active)} and passive {list(passive)}")
    if int(np.dot(e, axis)) != 0:
        raise _err(where, "axis parallel to the module: the joint axes must be normal to active->passive")
    lattice = _pair(f"{where} lattice_angles", d.get("lattice_angles", [0, 0]))
    for j, a in enumerate(lattice):
        if a not in (-90, 0, 90):
            raise _err(f"{where} lattice_angles[{j}]", f"{a} is not one of -90, 0, 90")
    posture = _pair(f"{where} posture", d.get("posture", list(lattice)))
    for j, a in enumerate(posture):
        if not -90.0 <= a <= 90.0:
            raise _err(f"{where} posture[{j}]", f"{a} deg is outside the joint range [-90, 90]")
    return Module(name, active, passive, axis, (int(lattice[0]), int(lattice[1])), posture)


def infer_connections(modules: tuple[Module, ...]) -> list[Connection]:
    """Connections from the lattice: facing connection surfaces of adjacent blocks.

    Raises ConfigurationError for facing surfaces of the same polarity.
    """
    blocks = [_block(i, m, k) for i, m in enumerate(modules) for k in ("active", "passive")]
    by_cell = {b.cell: b for b in blocks}
    found: list[Connection] = []
    for b in blocks:
        for n in b.surfaces():
            other = by_cell.get(tuple(c + d for c, d in zip(b.cell, n, strict=True)))
            if other is None or other.module == b.module:
                continue
            if tuple(-x for x in n) not in other.surfaces():
                continue
            if other.kind == b.kind:
                raise _err(
                    f"modules {modules[b.module].name} and {modules[other.module].name}",
                    f"{b.kind}-{b.kind} mating faces at cells {list(b.cell)} and "
                    f"{list(other.cell)}; active faces only mate with passive faces",
                )
            if b.kind == "active":
                found.append(Connection(b.module, other.module))
    return sorted(set(found), key=lambda c: (c.active, c.passive))


def _check_connection(modules, c: Connection, where: str) -> None:
    a, p = _block(c.active, modules[c.active], "active"), _block(c.passive, modules[c.passive], "passive")
    n = tuple(y - x for x, y in zip(a.cell, p.cell, strict=True))
    ok = sum(abs(x) for x in n) == 1 and n in a.surfaces() and tuple(-x for x in n) in p.surfaces()
    if not ok:
        raise _err(
            where,
            f"{modules[c.active].name}.active at {list(a.cell)} and {modules[c.passive].name}.passive "
            f"at {list(p.cell)} have no facing connection surfaces",
        )


def _touching_unmated(modules: tuple, reached: set[int]) -> str:
    """Why two touching blocks either side of the cut do not connect ("" where none touch)."""
    blocks = [_block(i, m, k) for i, m in enumerate(modules) for k in ("active", "passive")]
    by_cell, name = {b.cell: b for b in blocks}, lambda x: f"{modules[x.module].name}.{x.kind}"
    for b in (b for b in blocks if b.module in reached):
        for d in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)):
            o = by_cell.get(tuple(c + x for c, x in zip(b.cell, d, strict=True)))
            if o is None or o.module in reached:
                continue
            where = f"{name(b)} at {list(b.cell)} touches {name(o)} at {list(o.cell)}"
            if d in b.surfaces() and tuple(-x for x in d) in o.surfaces():
                return f" ({where} face to face, but 'connections' does not list them)"
            return (
                f" ({where} on none of {name(b if d not in b.surfaces() else o)}'s connection surfaces: "
                "a block connects by its end face and the two faces normal to its joint axis)"
            )
    return ""


def _connected(n_modules: int, connections) -> list[int]:
    """Module indices reachable from module 0."""
    adj: dict[int, set[int]] = {i: set() for i in range(n_modules)}
    for c in connections:
        adj[c.active].add(c.passive)
        adj[c.passive].add(c.active)
    seen, todo = {0}, [0]
    while todo:
        for j in adj[todo.pop()] - seen:
            seen.add(j)
            todo.append(j)
    return sorted(seen)


def _check_top(data: Any, source: str) -> None:
    if not isinstance(data, dict):
        raise _err(source, "expected a JSON object with a 'modules' list")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise _err(source, f"unknown key {sorted(unknown)[0]!r} (known: {', '.join(sorted(_TOP_KEYS))})")
    if "modules" not in data:
        raise _err(source, "missing field 'modules'")
    if not isinstance(data["modules"], list):
        raise _err(source, f"'modules' must be a list of modules, got {type(data['modules']).__name__}")
    if not data["modules"]:
        raise _err(source, "empty structure: 'modules' must list at least one module")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise _err(source, f"'{key}' must be text, got {type(data[key]).__name__}")


def _names_and_cells(modules: tuple) -> dict[str, int]:
    """Module name -> index; refuses a name used twice and two blocks in one cell."""
    names: dict[str, int] = {}
    cells: dict[tuple, str] = {}
    for i, m in enumerate(modules):
        if m.name in names:
            raise _err(f"module {i} ({m.name})", f"name already used by module {names[m.name]}")
        names[m.name] = i
        for kind, cell in (("active", m.active), ("passive", m.passive)):
            if cell in cells:
                raise _err(f"module {i} ({m.name}) {kind}", f"two blocks in cell {list(cell)} (also {cells[cell]})")
            cells[cell] = f"{m.name}.{kind}"
    return names


def _explicit_connections(data: list, modules: tuple, names: dict[str, int], source: str) -> tuple:
    if not isinstance(data, list):
        raise _err(source, "'connections' must be a list of {active: name, passive: name}")
    conns = []
    for k, c in enumerate(data):
        where = f"connection {k}"
        if not isinstance(c, dict) or set(c) != {"active", "passive"}:
            raise _err(where, f"expected {{'active': module, 'passive': module}}, got {c!r}")
        for key in ("active", "passive"):
            if not isinstance(c[key], str) or c[key] not in names:
                raise _err(where, f"unknown module {str(c[key])[:40]!r} (a module's name)")
        conn = Connection(names[c["active"]], names[c["passive"]])
        _check_connection(modules, conn, where)
        conns.append(conn)
    return tuple(sorted(set(conns), key=lambda c: (c.active, c.passive)))


def _mirror(data: Any, n_modules: int, source: str) -> tuple:
    if not isinstance(data, list):
        raise _err(source, f"'mirror' must be a list of CPG index pairs, got {type(data).__name__}")
    mirror = []
    for k, pair in enumerate(data):
        if (
            not isinstance(pair, list)
            or len(pair) != 2
            or not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 2 * n_modules for x in pair)
        ):
            raise _err(f"mirror {k}", f"expected two CPG indices in [0, {2 * n_modules}), got {pair!r}")
        mirror.append(tuple(pair))
    return tuple(mirror)


def parse(data: Any, source: str = "configuration") -> Morphology:
    """Validates a configuration (already decoded JSON) into a Morphology."""
    _check_top(data, source)
    modules = tuple(_parse_module(i, d) for i, d in enumerate(data["modules"]))
    names = _names_and_cells(modules)
    inferred = tuple(infer_connections(modules))  # refuses faces that would mate wrongly, listed or not
    if "connections" in data:
        connections = _explicit_connections(data["connections"], modules, names, source)
    else:
        connections = inferred
    reached = _connected(len(modules), connections)
    if len(reached) != len(modules):
        lost = [modules[i].name for i in range(len(modules)) if i not in reached]
        why = _touching_unmated(modules, set(reached))
        raise _err(source, f"structure falls apart: {', '.join(lost[:4])} not connected to {modules[0].name}{why}")
    return Morphology(
        name=str(data.get("name", source)),
        description=str(data.get("description", "")),
        modules=modules,
        connections=connections,
        mirror=_mirror(data.get("mirror", []), len(modules), source),
        notes=str(data.get("notes", "")),
    )


STRUCTURES = Registry("presets", "preset", ConfigurationError)  # the shipped structures, and any registered


def preset_names() -> list[str]:
    return STRUCTURES.names()


def load(config: str | Path | dict | Morphology) -> Morphology:
    """Loads a preset by name, a configuration file by path, or a configuration already decoded (the
    copy a run's config.json or best.json keeps)."""
    if isinstance(config, Morphology):
        return config
    return parse(read(config), str(config.get("name", "configuration")) if isinstance(config, dict) else str(config))


def layout(config: str | Path | dict | Morphology) -> tuple:
    """What of a configuration makes the robot (its modules, connections and mirror map; not its name,
    description or notes), comparable however the configuration was given."""
    m = load(config)
    return m.modules, m.connections, m.mirror


def read(config: str | Path | dict | Morphology) -> dict:
    """The decoded JSON of a preset (by name: shipped or registered) or a configuration file (by path),
    through the one reader (``jsonfile.read_json``: UTF-8, size and depth limits); decoded data or a
    Morphology as they are."""
    if isinstance(config, Morphology):
        return config.to_data()
    if isinstance(config, dict):
        return copy.deepcopy(config)
    if not isinstance(config, str | Path):
        raise ConfigurationError(
            f"a configuration is a preset name, a file, decoded JSON or a Morphology, not {type(config).__name__}"
        )
    return STRUCTURES.load(config)
