"""Gymnasium fronts of the get-up task: a single :class:`GetUpEnv` and a batched :class:`GetUpVectorEnv`.

Both run :class:`~getup_bench.tasks.core.GetUpCore`, so they share every line of task semantics.
``split="train"`` (default) uses the task's training robots, training bank and domain
randomization; ``split="eval"`` its evaluation robots and fixed evaluation bank, unrandomized.
"""

from __future__ import annotations

import functools
import inspect
import math
import os
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from getup_bench.backends import make_backend
from getup_bench.robots.robot import Robot
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import POSTURES, START_SOURCES, Bank, load_or_build
from getup_bench.tasks.core import GetUpCore, _to_np
from getup_bench.tasks.registry import DEPRECATED, get_spec
from getup_bench.tasks.spec import NO_RANDOMIZATION, DomainRandomization, TaskSpec


def observation_space() -> gym.spaces.Box:
    """A new observation space (each env owns its spaces, and so their samplers' seeds)."""
    return gym.spaces.Box(-np.inf, np.inf, shape=(sem.OBS_DIM,), dtype=np.float32)


def action_space() -> gym.spaces.Box:
    """A new action space: pitch velocities in rad/s."""
    return gym.spaces.Box(-2 * math.pi, 2 * math.pi, shape=(sem.ACT_DIM,), dtype=np.float32)


def resolve_spec(task: str | TaskSpec, assets: str | None = None) -> TaskSpec:
    spec = get_spec(task) if isinstance(task, str) else task
    return spec.with_assets(assets) if assets and assets != spec.assets else spec


@functools.cache
def _robot(name: str, assets: str, revision: int | None = None) -> Robot:
    """Robot ``name`` of asset set ``assets``; ``revision`` picks a built-in model revision."""
    from getup_bench import robots

    if assets == "builtin":
        return robots.builtin(name, revision)
    from getup_bench.robots.loader import MissingAssetError

    try:
        return robots.load(f"{assets}:{name}")
    except MissingAssetError as exc:
        if (assets, name) != ("uhg", "bez2") or not exc.missing_meshes:
            raise
        # bez2's torso mesh is in Git LFS upstream and absent from its archive: a known box stands in
        missing = ", ".join(str(p) for p in exc.missing_meshes)
        warnings.warn(f"uhg:bez2: {missing} is not installed; a placeholder box stands in", stacklevel=3)
        return robots.load(f"{assets}:{name}", primitive_substitutes=True)


@functools.lru_cache(maxsize=8)
def _procedural_robots(num: int, seed: int) -> tuple[Robot, ...]:
    from getup_bench.robots import build_robot, sample_morphology

    rng = np.random.default_rng(seed)
    return tuple(build_robot(sample_morphology(rng), source="sampled") for _ in range(num))


def task_robots(spec: TaskSpec, split: str) -> list[Robot]:
    """The robots a task trains (``split="train"``) or evaluates (``"eval"``) on."""
    if split not in ("train", "eval"):
        raise ValueError(f"split must be 'train' or 'eval', got {split!r}")
    if split == "train" and spec.procedural is not None:
        return list(_procedural_robots(spec.procedural.num_morphologies, spec.procedural.seed))
    names = spec.train_robots if split == "train" else spec.eval_robots
    return [_robot(n, spec.assets, spec.revision(n)) for n in names]


def default_train_bank_size(spec: TaskSpec) -> int:
    """States per training robot: procedural tasks spread the budget over many morphologies."""
    b = spec.banks
    return b.train_size if spec.procedural is None else max(64, b.train_size // 8)


def task_banks(
    spec: TaskSpec, robots: list[Robot], split: str, progress: bool = True, train_size: int | None = None
) -> list[Bank]:
    """Each robot's bank (cached). ``train_size`` overrides the training-bank size (quick tests)."""
    b = spec.banks
    if split == "train":
        size = train_size or default_train_bank_size(spec)
        return [load_or_build(r, "train", b.train_seed, size, b.train_generator, progress) for r in robots]
    return [load_or_build(r, "eval", b.eval_seed, b.eval_size, b.eval_generator, progress) for r in robots]


def _randomization(spec: TaskSpec, split: str, randomize: bool | None) -> DomainRandomization:
    if randomize is False:
        return NO_RANDOMIZATION
    if randomize is True:
        return spec.train_randomization
    return spec.train_randomization if split == "train" else spec.eval_randomization


def make_core(
    task: str | TaskSpec,
    num_envs: int,
    *,
    split: str = "train",
    backend: str = "mujoco",
    device: str | None = None,
    randomize: bool | None = None,
    assets: str | None = None,
    seed: int | None = None,
    robots: list[Robot] | None = None,
    banks: list[Bank] | None = None,
    train_bank_size: int | None = None,
    progress: bool = True,
    bank_file: str | os.PathLike | None = None,
) -> tuple[TaskSpec, GetUpCore]:
    """Build the batched task core (robots, banks, backend) of ``task`` for ``split``.

    ``bank_file`` (from ``getup-bench banks import``) runs only that bank's robot, from its states.
    """
    spec = resolve_spec(task, assets)
    robots = robots if robots is not None else task_robots(spec, split)
    if bank_file is not None:
        from getup_bench.tasks.bank_files import load_bank_file

        robots, banks = load_bank_file(bank_file, robots)
    if banks is None:
        banks = task_banks(spec, robots, split, progress, train_size=train_bank_size)
    be = make_backend(backend, robots, num_envs, device=device)
    semantics = sem.semantics_of(spec.semantics)
    return spec, GetUpCore(be, banks, _randomization(spec, split, randomize), seed=seed, semantics=semantics)


# make_core's keywords are the envs' keywords; robots and banks are accepted but not advertised
ENV_KWARGS = tuple(inspect.signature(make_core).parameters)[2:]
_INTERNAL_KWARGS = ("robots", "banks")


def check_env_kwargs(kwargs: dict[str, Any], extra: tuple[str, ...] = ()) -> None:
    """A ValueError naming the allowed keywords when ``gym.make``/``make_vec`` passed an unknown one."""
    unknown = sorted(set(kwargs) - set(ENV_KWARGS))
    if unknown:
        allowed = ", ".join(k for k in (*ENV_KWARGS, *extra) if k not in _INTERNAL_KWARGS)
        raise ValueError(f"unknown keyword argument(s) {unknown} for a getup-bench env; allowed: {allowed}")


def _check_display() -> None:
    """Fail at construction, not at the first render, when no window can be opened (Linux)."""
    import sys

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise gym.error.DependencyNotInstalled(
            "render_mode='human' opens MuJoCo's viewer and needs a display (DISPLAY is not set); "
            "use render_mode='rgb_array' or `getup-bench eval --video out.mp4`"
        )


def warn_if_deprecated(spec: TaskSpec, stacklevel: int = 3) -> None:
    """A FutureWarning naming the successor when ``spec`` uses a deprecated task version."""
    new = DEPRECATED.get(spec.semantics)
    if new is not None:
        successor = spec.id.removesuffix(f"-{spec.semantics}") + f"-{new}"
        warnings.warn(
            f"{spec.id} uses the deprecated task semantics {spec.semantics}, whose observation timing "
            f"differs from the paper's released environment; use {successor} (docs/task-v1.md). "
            f"{spec.semantics} stays registered, unchanged, so its results keep their meaning",
            FutureWarning,
            stacklevel=stacklevel,
        )


def _explicit_state(core: GetUpCore, state: dict, robot: str | None):
    """Validate ``options["state"]`` = {"qpos", "ctrl"} for one env; returns (robot index, qpos, ctrl)."""
    names = list(core.robot_names)
    if robot is None:
        if len(names) > 1:
            raise ValueError(
                f"options['robot'] is required with options['state'] on a multi-robot task: {names}"
            )
        robot = names[0]
    if robot not in names:
        raise ValueError(f"options['robot']={robot!r} is not one of this env's robots {names}")
    r = names.index(robot)
    m = core.robots[r].model
    try:
        qpos = np.asarray(state["qpos"], dtype=np.float64).reshape(m.nq)
        ctrl = np.asarray(state["ctrl"], dtype=np.float64).reshape(m.nu)
    except (KeyError, ValueError) as exc:
        raise ValueError(
            f"options['state'] must be {{'qpos': ({m.nq},), 'ctrl': ({m.nu},)}} for {robot}: {exc}"
        ) from exc
    if not (np.isfinite(qpos).all() and np.isfinite(ctrl).all()):
        raise ValueError("options['state'] contains NaN or infinite values")
    return r, qpos, ctrl


def _robot_index(core: GetUpCore, name: str) -> int:
    names = list(core.robot_names)
    if name not in names:
        raise ValueError(f"options['robot']={name!r} is not one of this env's robots {names}")
    return names.index(name)


class GetUpEnv(gym.Env):
    """One get-up episode at a time (Gymnasium API). Episodes end by termination or after 5 s
    (100 control steps in v0, 101 in v1 and v2 as in the released code)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    def __init__(
        self,
        task_id: str | TaskSpec = "GetUp-Wolfgang-v1",
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        **kwargs,
    ):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode={render_mode!r} is not supported: use 'rgb_array' (frames as arrays), "
                "'human' (MuJoCo's viewer) or `getup-bench eval --video out.mp4` for a video"
            )
        check_env_kwargs(kwargs, extra=("render_mode", "width", "height"))
        if not (isinstance(width, int) and isinstance(height, int) and 16 <= width <= 8192 and 16 <= height <= 8192):
            raise ValueError(f"width and height must be ints in [16, 8192] pixels, got {width!r} x {height!r}")
        if render_mode == "human":
            _check_display()
        self.width, self.height = width, height
        self._viewer: Any = None
        self._viewer_robot: int | None = None
        self.spec_task, self.core = make_core(task_id, 1, **kwargs)
        warn_if_deprecated(self.spec_task)
        self.task_id = self.spec_task.id
        self.split = kwargs.get("split", "train")
        self.observation_space = observation_space()
        self.action_space = action_space()
        self.render_mode = render_mode
        self._started = False
        # split="eval": resets walk every (robot, state) of the evaluation banks in order, from
        # position seed mod N after reset(seed=...), so N episodes from there are the protocol.
        self._bank_order = [(r, i) for r, b in enumerate(self.core.banks) for i in range(len(b))]
        self._cursor = 0

    RESET_OPTIONS = ("robot", "state", "bank_index")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.sampler.seed(seed)
            self._cursor = seed % len(self._bank_order)  # any seed still visits each state once
        options = options or {}
        unknown = sorted(set(options) - set(self.RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}: the env takes {', '.join(self.RESET_OPTIONS)}")
        if "state" in options:
            r, qpos, ctrl = _explicit_state(self.core, options["state"], options.get("robot"))
            obs = self.core.reset([0], robots=[r], qpos=[qpos], ctrl=[ctrl])
        elif "bank_index" in options:
            r = self._robot_option(options.get("robot"))
            obs = self.core.reset([0], robots=[r], bank_index=[self._bank_index(r, options["bank_index"])])
        elif options.get("robot") is not None:
            obs = self.core.reset([0], robots=[_robot_index(self.core, options["robot"])])
        elif self.split == "eval":
            r, i = self._bank_order[self._cursor % len(self._bank_order)]
            self._cursor += 1
            obs = self.core.reset([0], robots=[r], bank_index=[i])
        else:
            obs = self.core.reset([0])
        self._started = True
        return _to_np(obs)[0], {"robot": self._robot_name()}

    @property
    def episodes_per_cycle(self) -> int:
        """Resets in one pass over every state of the split's banks (the protocol's episode count)."""
        return len(self._bank_order)

    def _robot_option(self, robot: str | None) -> int:
        if robot is None:
            if len(self.core.robots) > 1:
                raise ValueError(f"options['robot'] is required with 'bank_index' on a multi-robot task: "
                                 f"{list(self.core.robot_names)}")  # fmt: skip
            return 0
        return _robot_index(self.core, robot)

    def _bank_index(self, r: int, index: Any) -> int:
        n = len(self.core.banks[r])
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= int(index) < n:
            raise ValueError(f"options['bank_index'] must be an int in [0, {n}) for {self.core.robot_names[r]}, got {index!r}")
        return int(index)

    def _robot_name(self) -> str:
        return str(self.core.robot_names[int(_to_np(self.core.backend.env_robot)[0])])

    def step(self, action):
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        res = self.core.step(np.asarray(action, dtype=np.float64).reshape(1, sem.ACT_DIM))
        term, trunc = bool(_to_np(res.terminated)[0]), bool(_to_np(res.truncated)[0])
        info: dict[str, Any] = {"robot": self._robot_name()}
        if term or trunc:
            info["is_success"] = bool(_to_np(res.success)[0])
            info["time_to_stand"] = float(_to_np(res.time_to_stand)[0])
            info["unstable"] = bool(_to_np(res.unstable)[0])
            info["start_posture"] = POSTURES[int(_to_np(self.core.start_posture)[0])]
            info["start_source"] = START_SOURCES[int(_to_np(self.core.start_source)[0])]
            self._started = False
        return _to_np(res.obs)[0], float(_to_np(res.reward)[0]), term, trunc, info

    def render(self):
        r = int(_to_np(self.core.backend.env_robot)[0])
        robot, qpos = self.core.robots[r], self.core.backend.get_qpos(0)
        if self.render_mode == "rgb_array":
            from getup_bench.robots.render import render_array

            return render_array(robot, qpos, width=self.width, height=self.height)
        if self.render_mode == "human":
            self._show(r, robot, qpos)
        return None

    def _show(self, r: int, robot, qpos) -> None:
        """Draw the current state in MuJoCo's passive viewer (one window; reopened when the robot changes)."""
        import mujoco
        import mujoco.viewer

        if self._viewer is not None and (self._viewer_robot != r or not self._viewer.is_running()):
            self._viewer.close()
            self._viewer = None
        if self._viewer is None:
            self._viewer_data = mujoco.MjData(robot.model)
            try:
                self._viewer = mujoco.viewer.launch_passive(robot.model, self._viewer_data)
            except Exception as exc:  # no display, no GLFW, or macOS without mjpython
                raise gym.error.DependencyNotInstalled(
                    f"render_mode='human' could not open MuJoCo's viewer ({exc}); use render_mode='rgb_array' "
                    "or `getup-bench eval --video out.mp4`"
                ) from None
            self._viewer_robot = r
        self._viewer_data.qpos[:] = qpos
        mujoco.mj_forward(robot.model, self._viewer_data)
        self._viewer.sync()

    def close(self):
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self.core.close()


class GetUpVectorEnv(VectorEnv):
    """``num_envs`` get-up episodes stepped together; finished envs reset in the same step.

    ``infos`` holds per-env arrays: ``robot`` (the robot of the step's episode), and where an episode ended (mask
    ``_final_obs``): ``final_obs``, ``is_success``, ``time_to_stand``, ``unstable``, ``start_posture`` (its
    start state's tasks.banks.POSTURES name), ``start_source`` (its tasks.banks.START_SOURCES name: the
    task's own bank, or the kind of posed training start).

    Return types follow the backend: numpy arrays on ``backend="mujoco"``; on ``backend="warp"`` the
    observations, rewards, ``terminated`` and ``truncated`` are torch tensors on the env's device
    (no copy to the host), actions may be torch tensors or numpy arrays, and ``infos`` is numpy.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        task_id: str | TaskSpec = "GetUp-Wolfgang-v1",
        num_envs: int = 16,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        **kwargs,
    ):
        if render_mode is not None:
            raise ValueError(
                f"the batched env does not render (render_mode={render_mode!r}): use "
                "gymnasium.make(id, render_mode='rgb_array') or `getup-bench eval --video out.mp4`"
            )
        check_env_kwargs(kwargs, extra=("num_envs",))
        self.spec_task, self.core = make_core(task_id, num_envs, **kwargs)
        steps = self.core.sem.max_steps
        if max_episode_steps not in (None, steps):  # make_vec passes the registered length
            self.core.close()
            raise ValueError(
                f"episodes of {self.spec_task.id} last {steps} steps ({self.core.sem.version}); the "
                f"batched env cannot cut them at {max_episode_steps}: leave max_episode_steps out"
            )
        warn_if_deprecated(self.spec_task)
        self.task_id = self.spec_task.id
        self.num_envs = num_envs
        self.render_mode = None
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._all = np.arange(num_envs)
        self._obs = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset every env. ``options``: ``robot`` (a name: every env on that robot) and/or
        ``state`` (an explicit start state, see :class:`GetUpEnv`) for all of them."""
        if seed is not None:
            self.core.sampler.seed(seed)
        options = options or {}
        unknown = sorted(set(options) - {"state", "robot"})
        if unknown:
            raise ValueError(
                f"unknown reset options {unknown}: the vector env takes 'robot' and 'state' and always "
                "resets every env (finished episodes reset on their own, in the same step)"
            )
        n = self.num_envs
        if "state" in options:
            warnings.warn("options['state'] on a vector env resets every env to that state", stacklevel=2)
            r, qpos, ctrl = _explicit_state(self.core, options["state"], options.get("robot"))
            obs = self.core.reset(self._all, robots=[r] * n, qpos=[qpos] * n, ctrl=[ctrl] * n)
        elif options.get("robot") is not None:
            obs = self.core.reset(self._all, robots=[_robot_index(self.core, options["robot"])] * n)
        else:
            obs = self.core.reset(self._all)
        self._obs = obs
        return obs, {"robot": self._robot_names()}

    def _robot_names(self) -> np.ndarray:
        return self.core.robot_names[_to_np(self.core.backend.env_robot)]

    def _start_postures(self) -> np.ndarray:
        return np.asarray(POSTURES)[_to_np(self.core.start_posture)]

    def step(self, actions):
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        res = self.core.step(actions)
        done = res.terminated | res.truncated
        obs = res.obs
        infos: dict[str, Any] = {"robot": self._robot_names()}
        done_np = _to_np(done).astype(bool)
        if done_np.any():
            infos["final_obs"] = _to_np(obs).copy()
            infos["_final_obs"] = done_np
            infos["is_success"] = _to_np(res.success).astype(bool) & done_np
            infos["_is_success"] = done_np
            infos["time_to_stand"] = np.where(done_np, _to_np(res.time_to_stand), np.nan)
            infos["_time_to_stand"] = done_np
            infos["unstable"] = _to_np(res.unstable).astype(bool) & done_np
            infos["_unstable"] = done_np
            infos["start_posture"] = np.where(done_np, self._start_postures(), "")
            infos["_start_posture"] = done_np
            infos["start_source"] = np.where(
                done_np, np.asarray(START_SOURCES)[_to_np(self.core.start_source)], ""
            )
            infos["_start_source"] = done_np
            ids = np.flatnonzero(done_np)
            fresh = self.core.reset(ids)
            obs = obs.clone() if hasattr(obs, "clone") else obs.copy()
            obs[self.core.backend.asarray(ids)] = fresh
        self._obs = obs
        return obs, res.reward, res.terminated, res.truncated, infos

    def close_extras(self, **kwargs):
        self.core.close()
