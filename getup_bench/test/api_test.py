"""API conformance tests for get-up envs (like ``pettingzoo.test.api_test``).

``api_test(env)`` checks a single Gymnasium env and ``vector_api_test(venv)`` a batched one: spaces,
dtypes and shapes, the reset/step contract, bit-for-bit seeded determinism, the info keys (``robot``
every step; ``is_success``/``time_to_stand`` when an episode ends), the SAME_STEP autoreset contract
(``final_obs``), NaN actions raising ``ValueError``, episodes of at most 100 steps and truncation at
exactly 100. ``api_test`` also runs Gymnasium's and Stable-Baselines3's ``check_env``. Any task (a
registered id or a user ``TaskSpec``) passes them when it follows the v0 task contract. Failures
raise :class:`APITestError` naming the check.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from getup_bench.tasks import semantics as sem


def _semantics(env) -> sem.Semantics:
    """The task semantics of a getup-bench env (its core's), v0's for any other env."""
    core = getattr(getattr(env, "unwrapped", env), "core", None)
    return getattr(core, "sem", sem.V0)
EPISODE_END_KEYS = ("is_success", "time_to_stand", "unstable")

# Checker warnings that are expected for this task family (unbounded observations, rad/s actions).
_ALLOWED_WARNINGS = (
    "symmetric and normalized",  # actions are rad/s in [-2 pi, 2 pi]
    "space minimum value is -infinity",  # observations are unbounded, like upstream's
    "space maximum value is infinity",
    "is different from the unwrapped version",  # the _NaNFreeInfo wrapper
)


class APITestError(AssertionError):
    """An env broke the get-up API contract; the message names the check."""


def _expect(ok: Any, msg: str) -> None:
    if not ok:
        raise APITestError(msg)


def _np(x: Any) -> np.ndarray:
    return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)


def _check_spaces(obs_space: gym.Space, act_space: gym.Space, where: str) -> None:
    _expect(isinstance(obs_space, gym.spaces.Box), f"{where}observation space must be a Box")
    _expect(isinstance(act_space, gym.spaces.Box), f"{where}action space must be a Box")
    _expect(obs_space.shape == (sem.OBS_DIM,), f"{where}observation shape {obs_space.shape} != (27,)")
    _expect(act_space.shape == (sem.ACT_DIM,), f"{where}action shape {act_space.shape} != (5,)")
    _expect(obs_space.dtype == np.float32, f"{where}observation dtype {obs_space.dtype} != float32")
    _expect(act_space.dtype == np.float32, f"{where}action dtype {act_space.dtype} != float32")
    _expect(
        np.all(np.isfinite(act_space.low)) and np.all(np.isfinite(act_space.high)),
        f"{where}action bounds must be finite",
    )


def _check_obs(obs: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = _np(obs)
    _expect(arr.shape == shape, f"{what}: observation shape {arr.shape} != {shape}")
    _expect(arr.dtype == np.float32, f"{what}: observation dtype {arr.dtype} != float32")
    _expect(np.isfinite(arr).all(), f"{what}: observation has NaN or infinite values")
    return arr


def _check_fresh(obs: np.ndarray, what: str) -> None:
    """A fresh episode's observation carries a zero previous action (its last 5 entries)."""
    _expect(np.all(obs[..., -sem.ACT_DIM :] == 0), f"{what}: a fresh episode must observe previous action 0")


def _check_end(success: Any, tts: Any, what: str, max_steps: int) -> None:
    """``is_success`` is a bool; ``time_to_stand`` is in [0, 5] s when successful, NaN otherwise."""
    _expect(isinstance(success, bool | np.bool_), f"{what}: is_success must be a bool, got {type(success)}")
    tts = float(tts)
    if success:
        horizon = max_steps * sem.V0.control_dt
        _expect(0.0 <= tts <= horizon, f"{what}: time_to_stand {tts} outside [0, {horizon}] on success")
    else:
        _expect(np.isnan(tts), f"{what}: time_to_stand must be NaN when not successful, got {tts}")


def _check_step(out: tuple, what: str) -> tuple:
    _expect(isinstance(out, tuple) and len(out) == 5, f"{what}: step must return a 5-tuple")
    obs, rew, term, trunc, info = out
    obs = _check_obs(obs, (sem.OBS_DIM,), what)
    _expect(isinstance(rew, float | np.floating), f"{what}: reward must be a float, got {type(rew)}")
    _expect(np.isfinite(rew), f"{what}: reward {rew} is not finite")
    for name, flag in (("terminated", term), ("truncated", trunc)):
        _expect(isinstance(flag, bool | np.bool_), f"{what}: {name} must be a bool, got {type(flag)}")
    _expect(isinstance(info, dict), f"{what}: info must be a dict")
    _expect(isinstance(info.get("robot"), str), f"{what}: info['robot'] (str) is required every step")
    return obs, float(rew), bool(term), bool(trunc), info


def _check_reset(out: tuple, what: str) -> np.ndarray:
    _expect(isinstance(out, tuple) and len(out) == 2, f"{what}: reset must return (obs, info)")
    obs, info = out
    obs = _check_obs(obs, (sem.OBS_DIM,), what)
    _expect(isinstance(info, dict), f"{what}: reset info must be a dict")
    _expect(isinstance(info.get("robot"), str), f"{what}: reset info['robot'] (str) is required")
    _check_fresh(obs, what)
    return obs


def _rollout(env: gym.Env, seed: int, steps: int) -> list:
    """Seeded trajectory (obs bytes, reward, flags, robot), resetting unseeded between episodes."""
    rng = np.random.default_rng(seed)
    lo, hi = env.action_space.low, env.action_space.high
    obs, info = env.reset(seed=seed)
    trace: list = [(_np(obs).tobytes(), info["robot"])]
    for _ in range(steps):
        obs, rew, term, trunc, info = env.step(rng.uniform(lo, hi).astype(np.float32))
        trace.append((_np(obs).tobytes(), float(rew), bool(term), bool(trunc), info["robot"]))
        if term or trunc:
            trace.append(("end", info.get("is_success"), repr(info.get("time_to_stand"))))
            obs, info = env.reset()
            trace.append((_np(obs).tobytes(), info["robot"]))
    return trace


class _NaNFreeInfo(gym.Wrapper):
    """Maps NaN floats in ``info`` to None for Gymnasium's checker only.

    Its step-determinism check compares infos with ``==``, and NaN (``time_to_stand`` of a failed
    episode, which a bank state that terminates at once produces) never equals itself. Our own
    determinism check compares everything bit for bit.
    """

    def step(self, action):
        obs, rew, term, trunc, info = self.env.step(action)
        info = {k: None if isinstance(v, float) and np.isnan(v) else v for k, v in info.items()}
        return obs, rew, term, trunc, info


def _run_checkers(env: gym.Env, sb3: bool) -> None:
    """Gymnasium's and SB3's ``check_env``; fails on any warning outside the expected ones."""
    from gymnasium.utils.env_checker import check_env as gym_check_env

    raw = env.unwrapped
    checkers: list[tuple[str, Callable[[], None]]] = [
        (
            "gymnasium check_env",
            lambda: gym_check_env(_NaNFreeInfo(raw), skip_render_check=True, skip_close_check=True),
        )
    ]
    if sb3:
        from stable_baselines3.common.env_checker import check_env as sb3_check_env

        checkers.append(("stable-baselines3 check_env", lambda: sb3_check_env(raw, warn=True)))
    for name, run in checkers:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                run()
            except Exception as exc:
                raise APITestError(f"{name} failed: {type(exc).__name__}: {exc}") from exc
        bad = [str(w.message) for w in caught if not any(a in str(w.message) for a in _ALLOWED_WARNINGS)]
        bad = [m for m in bad if "is deprecated" not in m]
        _expect(not bad, f"{name} warned: {bad}")


def api_test(env: gym.Env, num_steps: int = 250, seed: int = 0, *, checkers: bool = True) -> None:
    """Check a single get-up env (raw or made with ``gymnasium.make``); raises :class:`APITestError`.

    ``num_steps`` random-action steps (more than the horizon: 100 steps in v0, 101 in v1), a zero-action
    episode, a NaN action, two seeded rollouts compared bit for bit, and with ``checkers`` Gymnasium's
    and SB3's ``check_env``. The env is left reset, not closed.
    """
    _expect(isinstance(env, gym.Env), f"api_test needs a gymnasium.Env, got {type(env).__name__}")
    max_steps = _semantics(env).max_steps  # the horizon: 100 steps (v0) or 101
    _expect(num_steps > max_steps, f"num_steps must exceed {max_steps} to reach a truncation")
    _check_spaces(env.observation_space, env.action_space, "")

    # Random actions over several episodes: length, truncation and end-of-episode info.
    env.action_space.seed(seed)
    _check_reset(env.reset(seed=seed), "reset(seed)")
    length = ended = 0
    for t in range(num_steps):
        what = f"step {t}"
        _, _, term, trunc, info = _check_step(env.step(env.action_space.sample()), what)
        length += 1
        _expect(length <= max_steps, f"{what}: episode longer than {max_steps} steps")
        _expect(not (trunc and length != max_steps), f"{what}: truncated at step {length}, not {max_steps}")
        _expect(term or trunc or length < max_steps, f"{what}: episode not over after {max_steps} steps")
        if term or trunc:
            missing = [k for k in EPISODE_END_KEYS if k not in info]
            _expect(not missing, f"{what}: episode-end info lacks {missing}")
            _check_end(info["is_success"], info["time_to_stand"], what, max_steps)
            ended += 1
            length = 0
            _check_reset(env.reset(), f"reset after step {t}")
        else:
            stray = [k for k in EPISODE_END_KEYS if k in info]
            _expect(not stray, f"{what}: {stray} in info before the episode ended")
    _expect(ended > 0, "no episode ended within num_steps")

    # Zero actions: the episode ends by the horizon, by truncation exactly there unless terminated.
    _check_reset(env.reset(seed=seed + 1), "reset(seed + 1)")
    zero = np.zeros(sem.ACT_DIM, np.float32)
    for t in range(1, max_steps + 1):
        _, _, term, trunc, _ = _check_step(env.step(zero), f"zero-action step {t}")
        if term or trunc:
            break
    _expect(term or trunc, f"zero-action episode not over after {max_steps} steps")
    _expect(term or t == max_steps, f"zero-action episode truncated at step {t}, not {max_steps}")
    try:
        env.step(zero)
    except gym.error.ResetNeeded:
        pass
    else:
        raise APITestError("step() after the episode ended must raise gymnasium.error.ResetNeeded")

    # A NaN action is refused with a clear ValueError and leaves the env usable.
    env.reset(seed=seed)
    nan = zero.copy()
    nan[0] = np.nan
    try:
        env.step(nan)
    except ValueError as exc:
        _expect("nan" in str(exc).lower(), f"the NaN-action error should say so: {exc}")
    else:
        raise APITestError("a NaN action must raise ValueError")
    _check_step(env.step(zero), "step after a refused NaN action")

    # Seeded determinism, bit for bit, across an episode boundary.
    steps = max_steps + 5
    first = _rollout(env, seed, steps)
    _expect(first == _rollout(env, seed, steps), "same seed, different trajectory")
    _expect(first[0] != _rollout(env, seed + 1, 0)[0], "reset(seed) ignores the seed: two seeds, one start")

    if checkers:
        _run_checkers(env, sb3=True)
    env.reset(seed=seed)


def _vector_rollout(venv: gym.vector.VectorEnv, seed: int, steps: int) -> list:
    rng = np.random.default_rng(seed)
    space = venv.action_space
    obs, infos = venv.reset(seed=seed)
    trace: list = [_np(obs).tobytes(), list(infos["robot"])]
    for _ in range(steps):
        obs, rew, term, trunc, infos = venv.step(rng.uniform(space.low, space.high).astype(np.float32))
        trace += [_np(x).tobytes() for x in (obs, rew, term, trunc)]
        trace.append(list(infos["robot"]))
        if "final_obs" in infos:
            trace += [_np(infos["final_obs"]).tobytes(), _np(infos["_final_obs"]).tobytes()]
    return trace


def vector_api_test(venv: gym.vector.VectorEnv, num_steps: int = 250, seed: int = 0) -> None:
    """Check a batched get-up env (``gymnasium.make_vec``); raises :class:`APITestError`.

    Like :func:`api_test` per slot, plus the SAME_STEP autoreset contract: where an episode ends,
    ``infos["final_obs"]`` (mask ``_final_obs``) holds its last observation and the returned one
    starts the next episode. The env is left reset, not closed.
    """
    _expect(isinstance(venv, gym.vector.VectorEnv), f"needs a gymnasium VectorEnv, got {type(venv).__name__}")
    semantics = _semantics(venv)
    max_steps = semantics.max_steps  # the horizon: 100 steps (v0) or 101
    _expect(num_steps > max_steps, f"num_steps must exceed {max_steps} to reach a truncation")
    n = venv.num_envs
    _expect(isinstance(n, int) and n >= 1, f"num_envs must be a positive int, got {n!r}")
    _check_spaces(venv.single_observation_space, venv.single_action_space, "single ")
    batched = gym.vector.utils.batch_space
    _expect(venv.observation_space == batched(venv.single_observation_space, n), "batched obs space")
    _expect(venv.action_space == batched(venv.single_action_space, n), "batched action space")
    mode = venv.metadata.get("autoreset_mode")
    _expect(mode == AutoresetMode.SAME_STEP, f"metadata['autoreset_mode'] must be SAME_STEP, got {mode!r}")
    shape = (n, sem.OBS_DIM)

    def robots(infos: dict, what: str) -> None:
        r = infos.get("robot")
        _expect(r is not None and len(r) == n, f"{what}: infos['robot'] needs one name per env")
        _expect(all(isinstance(x, str | np.str_) for x in r), f"{what}: infos['robot'] must hold str")

    obs, infos = venv.reset(seed=seed)
    _check_fresh(_check_obs(obs, shape, "reset(seed)"), "reset(seed)")
    robots(infos, "reset(seed)")
    venv.action_space.seed(seed)
    lengths = np.zeros(n, np.int64)
    ended = 0
    previous = np.zeros((n, sem.ACT_DIM), np.float32)  # each episode's action before this step's
    for t in range(num_steps):
        what = f"step {t}"
        action = venv.action_space.sample()
        shown = previous if semantics.obs_previous_action else action  # v1 observes the one before
        previous = action.copy()
        out = venv.step(action)
        _expect(isinstance(out, tuple) and len(out) == 5, f"{what}: step must return a 5-tuple")
        obs, rew, term, trunc, infos = out
        obs = _check_obs(obs, shape, what)
        rew, term, trunc = _np(rew), _np(term), _np(trunc)
        _expect(rew.shape == (n,) and np.isfinite(rew).all(), f"{what}: rewards must be finite, shape ({n},)")
        for name, flag in (("terminated", term), ("truncated", trunc)):
            _expect(flag.shape == (n,) and flag.dtype == bool, f"{what}: {name} must be bool, shape ({n},)")
        _expect(not (term & trunc).any(), f"{what}: an env is both terminated and truncated")
        robots(infos, what)
        done = term | trunc
        lengths += 1
        _expect((lengths <= max_steps).all(), f"{what}: an episode is longer than {max_steps} steps")
        _expect((lengths[trunc] == max_steps).all(), f"{what}: truncation before step {max_steps}")
        _expect(done[lengths == max_steps].all(), f"{what}: an episode is not over after {max_steps} steps")
        if done.any():
            for key in ("final_obs", *EPISODE_END_KEYS):
                _expect(key in infos, f"{what}: infos lacks {key!r} where an episode ended")
                mask = _np(infos.get(f"_{key}", np.zeros(n, bool)))
                _expect(
                    np.array_equal(mask, done), f"{what}: infos['_{key}'] must equal terminated | truncated"
                )
            final = _check_obs(infos["final_obs"], shape, f"{what} final_obs")
            _expect(np.isfinite(final[done]).all(), f"{what}: final_obs has NaN where an episode ended")
            stable = done & ~_np(infos["unstable"]).astype(bool)  # a blown-up slot's obs is zeros
            _expect(
                np.allclose(final[stable, -sem.ACT_DIM :], shown[stable], atol=1e-6),
                f"{what}: final_obs must be the ended episode's last observation (ending with its action)",
            )
            previous[done] = 0.0
            _check_fresh(obs[done], f"{what} (autoreset, SAME_STEP)")
            for i in np.flatnonzero(done):
                _check_end(_np(infos["is_success"])[i], _np(infos["time_to_stand"])[i], f"{what} env {i}", max_steps)
            ended += int(done.sum())
            lengths[done] = 0
        else:
            _expect(not _np(infos.get("_final_obs", np.zeros(n, bool))).any(), f"{what}: stray final_obs")
    _expect(ended > 0, "no episode ended within num_steps")

    # Zero actions from a fresh reset: every env ends by the horizon.
    venv.reset(seed=seed + 1)
    over = np.zeros(n, bool)
    zero = np.zeros((n, sem.ACT_DIM), np.float32)
    for t in range(1, max_steps + 1):
        _, _, term, trunc, _ = venv.step(zero)
        term, trunc = _np(term), _np(trunc)
        _expect(not trunc.any() or t == max_steps, f"zero actions: truncated at step {t}")
        over |= term | trunc
    _expect(over.all(), f"zero actions: an episode is not over after {max_steps} steps")

    # NaN in one env's action is refused with a clear ValueError.
    venv.reset(seed=seed)
    nan = zero.copy()
    nan[n - 1, 0] = np.nan
    try:
        venv.step(nan)
    except ValueError as exc:
        _expect("nan" in str(exc).lower(), f"the NaN-action error should say so: {exc}")
    else:
        raise APITestError("a NaN action must raise ValueError")

    steps = max_steps + 5
    a, b = _vector_rollout(venv, seed, steps), _vector_rollout(venv, seed, steps)
    _expect(a == b, "same seed, different vector trajectory")
    _expect(
        a[0] != _vector_rollout(venv, seed + 1, 0)[0], "reset(seed) ignores the seed: two seeds, one start"
    )
    venv.reset(seed=seed)
