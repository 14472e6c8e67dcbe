"""Offscreen mp4 of a few deterministic evaluation episodes (imageio + ffmpeg, headless GL)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from getup_bench._io import atomic_write_bytes
from getup_bench.eval.evaluate import PolicyFn
from getup_bench.tasks.core import _to_np
from getup_bench.tasks.envs import make_core, resolve_spec, task_banks, task_robots
from getup_bench.tasks.spec import TaskSpec


def _camera(robot, qpos: np.ndarray) -> mujoco.MjvCamera:
    """A fixed camera for one episode: framed on the standing robot above the fallen trunk."""
    from getup_bench.robots.render import frame_camera

    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos
    d.qpos[:2] = qpos[:2]  # free joint x, y of the episode's start
    mujoco.mj_forward(m, d)
    cam = frame_camera(m, d)
    cam.distance *= 1.3
    return cam


def record_video(
    policy: PolicyFn,
    task: str | TaskSpec,
    path: str | os.PathLike,
    episodes: int = 3,
    robots: list[str] | None = None,
    fps: int = 20,
) -> Path:
    """Render ``episodes`` evaluation episodes (the first bank states) per robot into one mp4."""
    import imageio.v2 as imageio

    from getup_bench.robots.render import render_frame

    spec = resolve_spec(task)
    chosen = [r for r in task_robots(spec, "eval") if robots is None or r.name in robots]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp, "video.mp4")
        writer = imageio.get_writer(out, fps=fps, codec="libx264", macro_block_size=8)
        renderer = None
        try:
            for robot, bank in zip(chosen, task_banks(spec, chosen, "eval"), strict=True):
                _, core = make_core(spec, 1, split="eval", robots=[robot], banks=[bank], seed=0)
                for k in range(min(episodes, len(bank))):
                    obs = core.reset([0], robots=[0], bank_index=[k])
                    cam = _camera(robot, core.backend.get_qpos(0))
                    renderer, frame = render_frame(robot, core.backend.get_qpos(0), renderer, camera=cam)
                    writer.append_data(frame)
                    for _ in range(core.sem.max_steps):
                        res = core.step(np.asarray(policy(_to_np(obs).astype(np.float32)), np.float64))
                        obs = res.obs
                        renderer, frame = render_frame(robot, core.backend.get_qpos(0), renderer, camera=cam)
                        writer.append_data(frame)
                        if bool(_to_np(res.terminated | res.truncated)[0]):
                            break
                    for _ in range(fps // 2):  # hold the last frame for half a second
                        writer.append_data(frame)
                renderer.close()  # the next robot has another model
                renderer = None
                core.close()
        finally:
            writer.close()
            if renderer is not None:
                renderer.close()
        return atomic_write_bytes(path, out.read_bytes())
