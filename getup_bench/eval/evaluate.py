"""Evaluate a policy on a task's fixed evaluation banks: every bank state exactly once per robot."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import POSTURES, postures, start_poses
from getup_bench.tasks.core import _to_np
from getup_bench.tasks.envs import make_core, resolve_spec, task_banks, task_robots
from getup_bench.tasks.spec import TaskSpec

PolicyFn = Callable[[np.ndarray], np.ndarray]  # obs (N, 27) float32 -> actions (N, 5) rad/s

# How an episode ended: standing (success), half up (head 0.4-0.8 H: sitting or kneeling),
# low (head below 0.4 H: lying or on all fours), terminated (tipped over or spun), or other
# (head above 1.2 H, which only a tall jump gives).
OUTCOMES = ("stood", "half_up", "low", "terminated", "other")
HALF_UP = 0.4  # head height, as a fraction of H, above which a failed episode is "half up"


def outcomes(ep: dict, semantics: sem.Semantics) -> np.ndarray:
    """The :data:`OUTCOMES` name of each episode of :func:`run_episodes` on a task of ``semantics``
    (half up: from :data:`HALF_UP` to the bottom of its success band)."""
    h = ep["final_relative_height"]
    kind = np.where(h < HALF_UP, "low", np.where(h < 1.0 - semantics.success_band, "half_up", "other"))
    kind = np.where(ep["terminated"], "terminated", kind)
    return np.where(ep["success"], "stood", kind)


def breakdown(start: np.ndarray, end: np.ndarray) -> dict[str, dict[str, int]]:
    """``{start posture: {outcome: episodes}}`` from per-episode posture and outcome names."""
    return {p: {o: int(np.sum((start == p) & (end == o))) for o in OUTCOMES} for p in POSTURES}


def run_episodes(core, policy: PolicyFn, bank_index: np.ndarray, on_step=None) -> dict:
    """Run one episode per bank state of a single-robot core; returns per-episode arrays (and
    the true relative head height at each episode's last step). ``on_step(core, res, live)`` is
    called after every step with its result and the episodes that were still running."""
    n = core.backend.num_envs
    ids = np.arange(n)
    obs = core.reset(ids, robots=np.zeros(n, dtype=np.int64), bank_index=bank_index)
    done = np.zeros(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    tts = np.full(n, np.nan)
    unstable = np.zeros(n, dtype=bool)
    episode_return = np.zeros(n)
    terminated = np.zeros(n, dtype=bool)
    final_height = np.zeros(n)
    for _ in range(core.sem.max_steps):
        action = np.asarray(policy(_to_np(obs).astype(np.float32)), dtype=np.float64)
        res = core.step(action)
        live = ~done
        if on_step is not None:
            on_step(core, res, live)
        episode_return[live] += _to_np(res.reward)[live]
        ended = live & _to_np(res.terminated | res.truncated).astype(bool)
        success[ended] = _to_np(res.success)[ended]
        tts[ended] = _to_np(res.time_to_stand)[ended]
        unstable[ended] = _to_np(res.unstable)[ended]
        terminated[ended] = _to_np(res.terminated)[ended]
        final_height[ended] = _to_np(core.relative_head_height)[ended]
        done |= ended
        obs = res.obs
        if done.all():
            break
    return {
        "success": success, "time_to_stand": tts, "unstable": unstable, "return": episode_return,
        "terminated": terminated, "final_relative_height": final_height,
    }  # fmt: skip


def evaluate_policy(
    policy: PolicyFn,
    task: str | TaskSpec,
    robots: list[str] | None = None,
    episodes: int | None = None,
    backend: str = "mujoco",
    device: str | None = None,
    assets: str | None = None,
    by_posture: bool = False,
    banks: list | None = None,
    lift_share: float = 0.0,
) -> dict[str, dict]:
    """Deterministic evaluation on the evaluation bank of each eval robot (100 states each in v0).

    Returns ``{robot: {success_rate, successes, episodes, time_to_stand_mean_s, bank_hash}}``;
    ``by_posture`` adds ``breakdown``: episodes per start posture and outcome (:func:`breakdown`).
    ``banks`` (one per chosen robot) replaces the evaluation banks, and ``lift_share`` turns the
    training lift on (:attr:`~getup_bench.tasks.core.GetUpCore.lift_share`), for diagnostics only.
    """
    spec = resolve_spec(task, assets)
    all_robots = task_robots(spec, "eval")
    chosen = [r for r in all_robots if robots is None or r.base_name in robots]
    if robots is not None and len(chosen) != len(set(robots)):
        unknown = sorted(set(robots) - {r.base_name for r in all_robots})
        raise ValueError(f"robots {unknown} are not evaluation robots of {spec.id}: {spec.eval_robots}")
    results: dict[str, dict] = {}
    for robot, bank in zip(chosen, banks or task_banks(spec, chosen, "eval"), strict=True):
        n = len(bank) if episodes is None else min(episodes, len(bank))
        _, core = make_core(
            spec, n, split="eval", backend=backend, device=device, robots=[robot], banks=[bank], seed=0
        )
        core.lift_share = lift_share
        try:
            ep = run_episodes(core, policy, np.arange(n))
        finally:
            core.close()
        ok = ep["success"]
        results[robot.base_name] = {
            "success_rate": float(ok.mean()),
            "successes": int(ok.sum()),
            "episodes": int(n),
            "time_to_stand_mean_s": float(np.nanmean(ep["time_to_stand"][ok])) if ok.any() else None,
            "unstable_episodes": int(ep["unstable"].sum()),
            "bank_hash": bank.hash,
        }
        if by_posture:
            start = postures(start_poses(robot, bank)[0][:n])
            results[robot.base_name]["breakdown"] = breakdown(start, outcomes(ep, core.sem))
    return results


class TrainingStartCheck:
    """A model-selection check that never sees the evaluation banks: the deterministic policy run
    once from each of ``episodes`` fixed states of every training robot's training bank (spread
    evenly over the bank), under evaluation conditions (no domain randomization, no lift)."""

    def __init__(self, task: str | TaskSpec, episodes: int, train_bank_size: int | None = None):
        if episodes < 1:
            raise ValueError(f"a training-start check needs at least 1 episode per robot, got {episodes}")
        self.spec = resolve_spec(task)
        self.episodes = int(episodes)
        self.train_bank_size = train_bank_size
        self._cores: list[tuple[object, np.ndarray]] | None = None

    def _build(self) -> list[tuple[object, np.ndarray]]:
        robots = task_robots(self.spec, "train")
        banks = task_banks(self.spec, robots, "train", progress=False, train_size=self.train_bank_size)
        cores = []
        for robot, bank in zip(robots, banks, strict=True):
            n = min(self.episodes, len(bank))
            index = np.unique(np.linspace(0, len(bank) - 1, n).round().astype(np.int64))
            _, core = make_core(
                self.spec, len(index), split="eval", robots=[robot], banks=[bank], seed=0, progress=False
            )
            cores.append((core, index))
        return cores

    def __call__(self, policy: PolicyFn) -> dict[str, float | int]:
        """``{stood, episodes, mean_return}`` over all training robots."""
        if self._cores is None:
            self._cores = self._build()
        stood = episodes = 0
        returns = []
        for core, index in self._cores:
            ep = run_episodes(core, policy, index)
            stood += int(ep["success"].sum())
            episodes += len(index)
            returns.append(ep["return"])
        return {"stood": stood, "episodes": episodes, "mean_return": float(np.concatenate(returns).mean())}

    def close(self) -> None:
        for core, _ in self._cores or ():
            core.close()
        self._cores = None
