"""Offscreen pictures and videos with MuJoCo's renderer (headless: EGL, else OSMesa)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import MtranError  # noqa: E402


def _camera(m: mujoco.MjModel, d: mujoco.MjData, distance: float | None = None) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = d.subtree_com[1]
    radius = float(np.max(np.linalg.norm(d.xpos[1:] - d.subtree_com[1], axis=1)))
    cam.distance = distance or 3.0 * radius + 0.3
    cam.azimuth, cam.elevation = 135.0, -25.0
    return cam


def frames(m: mujoco.MjModel, qpos: np.ndarray, width=480, height=360, distance=None) -> list[np.ndarray]:
    """Renders one RGB frame per row of ``qpos``: a camera that tracks the robot's centre of mass at
    the distance that frames the first one (the model's offscreen buffer grows to the size asked)."""
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, int(width))
    m.vis.global_.offheight = max(m.vis.global_.offheight, int(height))
    d = mujoco.MjData(m)
    try:
        r = mujoco.Renderer(m, height, width)
    except Exception as e:  # no GL on this machine
        raise MtranError(f"offscreen rendering unavailable ({e}); install libegl1 or libosmesa6") from None
    out = []
    with r:
        for q in np.atleast_2d(qpos):
            d.qpos[:] = q
            mujoco.mj_forward(m, d)
            cam = _camera(m, d, distance)
            distance = cam.distance  # fixed from the first frame: the view follows, it does not zoom
            r.update_scene(d, camera=cam)
            out.append(r.render().copy())
    return out


def encoder() -> str | None:
    """An ffmpeg for MP4: imageio-ffmpeg's (a dependency: its wheel carries one), else the system's."""
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return shutil.which("ffmpeg")


def picture(m: mujoco.MjModel, qpos: np.ndarray, path: str | Path, width=480, height=360) -> Path:
    """A PNG of the robot at ``qpos``."""
    from PIL import Image

    img = frames(m, qpos, width, height)[0]
    Image.fromarray(img).save(path)
    return Path(path)


def video(m: mujoco.MjModel, qpos: np.ndarray, path: str | Path, fps: int = 30, width=640, height=480, say=None):
    """An MP4 (H.264 through ffmpeg) of the robot at each ``qpos``; where no ffmpeg runs, a GIF beside
    it, said through ``say`` in one line. Returns the file written."""
    from PIL import Image

    imgs = frames(m, qpos, width, height)
    path = Path(path)
    if path.suffix == ".mp4":
        why = _mp4(imgs, path, fps, width, height)
        if why is None:
            return path
        if say:
            say(f"video: no MP4 ({why}): a GIF instead")
    path = path.with_suffix(".gif")
    pil = [Image.fromarray(i) for i in imgs]
    pil[0].save(path, save_all=True, append_images=pil[1:], duration=int(1000 / fps), loop=0)
    return path


def _mp4(imgs, path: Path, fps: int, width: int, height: int) -> str | None:
    """Writes the MP4; None, or why it could not."""
    ffmpeg = encoder()
    if ffmpeg is None:
        return "no ffmpeg: neither imageio-ffmpeg's nor one on PATH"
    cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}"]
    cmd += ["-r", str(fps), "-i", "-", "-pix_fmt", "yuv420p", str(path)]
    try:
        r = subprocess.run(cmd, input=np.stack(imgs).tobytes(), capture_output=True)
    except OSError as e:
        return f"{ffmpeg} does not run: {e.strerror or e}"
    if r.returncode != 0:
        path.unlink(missing_ok=True)
        last = (r.stderr.decode(errors="replace").strip().splitlines() or ["no message"])[-1]
        return f"ffmpeg failed: {last[:160]}"
    return None
