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


def _rollout(core, robot, policy: PolicyFn, k: int) -> tuple[bool, mujoco.MjvCamera, list[np.ndarray]]:
    """One deterministic episode from evaluation state ``k``: success, the episode's camera, and
    the pose after the reset and after every control step."""
    obs = core.reset([0], robots=[0], bank_index=[k])
    cam = _camera(robot, core.backend.get_qpos(0))
    poses = [core.backend.get_qpos(0).copy()]
    for _ in range(core.sem.max_steps):
        res = core.step(np.asarray(policy(_to_np(obs).astype(np.float32)), np.float64))
        obs = res.obs
        poses.append(core.backend.get_qpos(0).copy())
        if bool(_to_np(res.terminated | res.truncated)[0]):
            break
    return bool(_to_np(res.success)[0]), cam, poses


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
                    _, cam, poses = _rollout(core, robot, policy, k)
                    for q in poses:
                        renderer, frame = render_frame(robot, q, renderer, camera=cam)
                        writer.append_data(frame)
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


STRIP_TIMES_S = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0)


def record_strip(
    policy: PolicyFn,
    task: str | TaskSpec,
    path: str | os.PathLike,
    rows: int = 2,
    times_s: tuple[float, ...] = STRIP_TIMES_S,
    size: int = 240,
) -> Path:
    """A picture of the get-up: ``rows`` evaluation episodes of the first evaluation robot (the first
    bank states among the first 20 that the policy stands up from, else the first states) at
    ``times_s``, one row each."""
    from getup_bench.robots.render import image_format, render_frame, write_image

    image_format(path)  # refused before any episode runs
    spec = resolve_spec(task)
    robot = task_robots(spec, "eval")[0]
    bank = task_banks(spec, [robot], "eval")[0]
    _, core = make_core(spec, 1, split="eval", robots=[robot], banks=[bank], seed=0)
    wanted = sorted({round(t / core.sem.control_dt) for t in times_s})
    episodes = []  # (succeeded, camera, poses)
    try:
        for k in range(min(len(bank), 20)):
            episodes.append(_rollout(core, robot, policy, k))
            if sum(ok for ok, _, _ in episodes) >= rows:
                break
    finally:
        core.close()
    chosen = [e for e in episodes if e[0]][:rows] or episodes[:rows]
    renderer, lines = None, []
    try:
        for _, cam, poses in chosen:
            frames = []
            for step in wanted:  # an episode that ended early holds its last pose
                renderer, frame = render_frame(robot, poses[min(step, len(poses) - 1)], renderer, size, size, camera=cam)
                frames.append(frame)
            lines.append(np.concatenate(frames, axis=1))
    finally:
        if renderer is not None:
            renderer.close()
    return write_image(path, np.concatenate(lines, axis=0))
