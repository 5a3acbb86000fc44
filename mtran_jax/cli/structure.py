"""``mtran validate``, ``mtran show`` and ``mtran export-mjcf``: a configuration checked, summarised,
pictured and written as MJCF."""

from __future__ import annotations

from pathlib import Path

from ..errors import MtranError
from .options import settings_from
from .parser import output_file


def cmd_validate(args) -> int:
    from ..robot import mjcf, morphology

    morph = morphology.load(args.config)
    mjcf.build_model(morph, settings_from(args))  # the settings shape the model too (physics.root, module sizes)
    n = len(morph.connections)
    m = len(morph.modules)
    print(f"{morph.name}: valid ({m} module{'s' * (m != 1)}, {morph.num} CPGs, {n} connection{'s' * (n != 1)})")
    return 0


def _summary(morph, m) -> str:
    from ..robot import mjcf

    loops = m.neq
    conns = ", ".join(f"{morph.modules[c.active].name}.A-{morph.modules[c.passive].name}.P" for c in morph.connections)
    lines = [
        f"{morph.name}: {morph.description}",
        f"  modules {len(morph.modules)}, CPGs {morph.num}, mass {sum(m.body_mass):.2f} kg, "
        f"connections {len(morph.connections)}, closed loops {loops}",
        f"  connections: {conns or 'none'}",
        "  posture (deg): " + ", ".join(f"{mm.name} {mm.posture[0]:g}/{mm.posture[1]:g}" for mm in morph.modules),
    ]
    d = mjcf.init_data(m)
    lines.append(f"  centre of mass at rest: {d.subtree_com[1].round(3).tolist()} m")
    lines.append(f"  joint axes at rest: {_axes(m, d)}")
    return "\n".join(lines)


def _axes(m, d) -> str:
    """How many joints turn about each world axis at rest; all about one axis: a planar mechanism, whose
    joints cannot move it across that axis (a sideways push is met by the shape alone)."""
    import mujoco
    import numpy as np

    mujoco.mj_kinematics(m, d)
    axes = d.xaxis[m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE]
    names = ["x", "y", "z"]
    near = [names[int(np.argmax(np.abs(a)))] if np.max(np.abs(a)) > 0.99 else "other" for a in axes]
    counts = {n: near.count(n) for n in [*names, "other"] if n in near}
    text = ", ".join(f"{c} along {n}" if n != "other" else f"{c} oblique" for n, c in counts.items())
    if len(counts) == 1 and "other" not in counts:
        text += f" (planar: no joint moves the body across {next(iter(counts))})"
    return text


MAX_PIXELS = 8192  # a side of a picture


def _picture_file(path: str, width: int, height: int) -> None:
    """A picture the renderer can write: a size of at least a pixel, a format known by its suffix."""
    from PIL import Image

    for name, v in (("--width", width), ("--height", height)):
        if not 1 <= v <= MAX_PIXELS:  # GL's offscreen buffers end near 16,384; 8,192 square needs 5 GB
            raise MtranError(f"{name} {v}: must be 1 to {MAX_PIXELS} pixels")
    formats = {e for e, f in Image.registered_extensions().items() if f in Image.SAVE}
    if Path(path).suffix.lower() not in formats:
        raise MtranError(f"--out {path}: name a picture file (.png, .jpg, ...), not {Path(path).suffix or 'no suffix'}")


def cmd_show(args) -> int:
    from ..robot import mjcf, morphology

    if args.out:
        _picture_file(args.out, args.width, args.height)
    morph = morphology.load(args.config)
    m = mjcf.build_model(morph, settings_from(args))
    print(_summary(morph, m))
    if args.out:
        from ..analysis import render

        try:
            render.picture(m, mjcf.init_data(m).qpos, output_file(args.out), args.width, args.height)
        except OSError as e:
            raise MtranError(f"--out {args.out}: cannot write ({e.strerror or e})") from None
        print(f"picture: {args.out}")
    return 0


def cmd_export(args) -> int:
    from ..robot import mjcf, morphology

    morph = morphology.load(args.config)
    xml = mjcf.build_xml(morph, settings_from(args))
    mjcf.check_loops(__import__("mujoco").MjModel.from_xml_string(xml), morph)
    try:
        output_file(args.out).write_text(xml)
    except OSError as e:
        raise MtranError(f"--out {args.out}: cannot write ({e.strerror or e})") from None
    print(f"MJCF: {args.out}")
    return 0
