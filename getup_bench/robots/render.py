"""Offscreen PNG rendering of a robot (headless: EGL or OSMesa).

The GL backend is ``$MUJOCO_GL`` when set, else the first of ``egl`` and ``osmesa`` that can create a
context in this process. MuJoCo picks its default context class when it is imported, so the chosen
class is installed into ``mujoco.rendering.classic.gl_context`` before :class:`mujoco.Renderer` is built.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import mujoco
import numpy as np

from getup_bench.robots.loader import robot_geoms
from getup_bench.robots.robot import Robot

HEADLESS_BACKENDS: tuple[str, ...] = ("egl", "osmesa")
_CONTEXT_MODULES = {
    "egl": "mujoco.egl",
    "osmesa": "mujoco.osmesa",
    "glfw": "mujoco.glfw",
    "glx": "mujoco.glfw",
}
_selected: str | None = None


class RenderError(RuntimeError):
    """No OpenGL backend could render; the message names the MUJOCO_GL options tried."""


def _try_backend(name: str) -> type:
    module = _CONTEXT_MODULES.get(name)
    if module is None:
        raise RenderError(f"MUJOCO_GL={name!r} is not supported; use one of: {', '.join(_CONTEXT_MODULES)}")
    cls = importlib.import_module(module).GLContext
    ctx = cls(16, 16)
    try:
        ctx.make_current()
    finally:
        ctx.free()
    return cls


def select_backend() -> str:
    """Pick (once per process) and install the GL backend; raise :class:`RenderError` if none works."""
    global _selected
    if _selected is not None:
        return _selected
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    candidates = (requested,) if requested else HEADLESS_BACKENDS
    errors: list[str] = []
    for name in candidates:
        try:
            cls = _try_backend(name)
        except Exception as exc:  # ImportError, OSError, GL errors: try the next one
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
            continue
        importlib.import_module("mujoco.rendering.classic.gl_context").GLContext = cls
        _selected = name
        return name
    hint = (
        f"MUJOCO_GL={requested} was requested"
        if requested
        else "set MUJOCO_GL=egl (GPU or Mesa EGL: libegl1) or MUJOCO_GL=osmesa (software: apt-get install libosmesa6)"
    )
    raise RenderError("no OpenGL backend could create a context (" + "; ".join(errors) + f"). {hint}.")


def _robot_bounds(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """World-frame bounding box of the robot's geoms (from each geom's local AABB)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    pts = []
    for g in robot_geoms(model):
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        corners = centre + signs * half
        pts.append(data.geom_xpos[g] + corners @ data.geom_xmat[g].reshape(3, 3).T)
    if not pts:
        return data.xpos[1] - 0.1, data.xpos[1] + 0.1
    allp = np.concatenate(pts)
    return allp.min(0), allp.max(0)


def frame_camera(
    model: mujoco.MjModel, data: mujoco.MjData, azimuth: float = 140.0, elevation: float = -15.0
):
    """A free camera looking at the robot's bounding-box centre, far enough to fit all of it."""
    lo, hi = _robot_bounds(model, data)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    fovy = np.deg2rad(model.vis.global_.fovy)
    cam.distance = 1.05 * radius / np.sin(0.5 * fovy)
    cam.azimuth, cam.elevation = azimuth, elevation
    return cam


def render_array(
    robot: Robot, qpos: np.ndarray | None = None, width: int = 640, height: int = 480
) -> np.ndarray:
    """RGB image (height, width, 3) of ``robot`` at ``qpos`` (default: its nominal standing pose)."""
    select_backend()
    model = robot.model
    if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
        model = _with_offscreen(model, width, height)
    data = mujoco.MjData(model)
    data.qpos[:] = robot.nominal_qpos if qpos is None else qpos
    mujoco.mj_forward(model, data)
    cam = frame_camera(model, data)
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera=cam)
        return renderer.render().copy()


def _with_offscreen(model: mujoco.MjModel, width: int, height: int) -> mujoco.MjModel:
    import copy

    bigger = copy.deepcopy(model)
    bigger.vis.global_.offwidth = max(width, bigger.vis.global_.offwidth)
    bigger.vis.global_.offheight = max(height, bigger.vis.global_.offheight)
    return bigger


IMAGE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".webp": "WEBP"}


def render_png(
    robot: Robot, path: str | os.PathLike, qpos: np.ndarray | None = None, width: int = 640, height: int = 480
) -> Path:
    """Render ``robot`` offscreen and write the image atomically, in the format its extension names
    (.png, .jpg/.jpeg, .webp; anything else is a :class:`RenderError`); returns the path."""
    image_format(path)  # before rendering
    return write_image(path, render_array(robot, qpos, width, height))


def image_format(path: str | os.PathLike) -> str:
    """The PIL format ``path``'s extension names; :class:`RenderError` for any other extension."""
    fmt = IMAGE_FORMATS.get(Path(path).suffix.lower())
    if fmt is None:
        raise RenderError(f"{path}: unknown image type; end the file name in {', '.join(IMAGE_FORMATS)}")
    return fmt


def write_image(path: str | os.PathLike, rgb: np.ndarray) -> Path:
    """Write an RGB array atomically in the format ``path``'s extension names."""
    import io

    from PIL import Image

    from getup_bench._io import atomic_write_bytes

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format=image_format(path))
    return atomic_write_bytes(path, buf.getvalue())


def render_frame(
    robot: Robot,
    qpos: np.ndarray,
    renderer: mujoco.Renderer | None = None,
    width: int = 640,
    height: int = 480,
    camera: mujoco.MjvCamera | None = None,
) -> tuple[mujoco.Renderer, np.ndarray]:
    """One RGB frame of ``robot`` at ``qpos``, reusing ``renderer`` (created when ``None``).

    Returns ``(renderer, frame)``; close the renderer when done. ``camera`` defaults to one framing
    the robot in this pose. The size is capped at the model's offscreen buffer (default 640x480).
    """
    if renderer is None:
        select_backend()
        vis = robot.model.vis.global_
        renderer = mujoco.Renderer(
            robot.model, height=min(height, vis.offheight), width=min(width, vis.offwidth)
        )
    data = mujoco.MjData(robot.model)
    data.qpos[:] = qpos
    mujoco.mj_forward(robot.model, data)
    renderer.update_scene(data, camera=camera or frame_camera(robot.model, data))
    return renderer, renderer.render().copy()
