"""Stable-Baselines3 agents (``crossq``, ``sac``, ``tqc``) behind one VecEnv adapter.

:class:`SB3VecEnv` presents :class:`~getup_bench.tasks.envs.GetUpVectorEnv` as an SB3 ``VecEnv``:
finished episodes carry ``terminal_observation``, ``TimeLimit.truncated`` and ``is_success`` in their
info, so SB3's logger records ``rollout/success_rate``; ``VecMonitor`` adds episode returns/lengths.

SB3 squashes actions with tanh and rescales [-1, 1] to the action space, so the env receives rad/s.
The exported ONNX model bakes in the same ``tanh(mean) * 2*pi`` (deterministic actor mean).

CrossQ preset ``paper`` (uhg-spec §12) and what SB3's CrossQ (sb3-contrib) shares with SBX's:

* same: [512, 512, 256] ReLU for actor and both critics, lr 1e-3, batch 256, gamma 0.99, 16 envs,
  buffer 1e6, learning_starts 100k transitions, policy_delay 3, auto entropy (init 1, target -5),
  no target network, BatchRenorm in actor and critics including one on the raw input (momentum
  0.01 in torch convention = 0.99 in flax, 100k warm-up steps), Adam b1 = 0.5 (sb3-contrib default).
* ``train_freq=4`` counts vec-env steps in SB3 as in SBX (both use SB3's off-policy loop): every
  4 vec-steps = 64 transitions the model does ``gradient_steps=512`` updates (UTD 8).
* differs: torch vs JAX numerics; sb3-contrib's BatchRenorm has only a warm-up phase (no linear
  relaxation of r_max/d_max); the released training keeps the "best model" of an EvalCallback
  (5 episodes, mean reward, every 25k steps); ``paper`` evaluates the final policy, and
  ``select_every`` (preset ``cpu``) selects by success from fixed training starts instead.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from sb3_contrib import TQC
from stable_baselines3 import SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from getup_bench.agents.base import (
    Agent,
    AgentError,
    CheckLine,
    LiftSchedule,
    Policy,
    ProgressBar,
    check_start_shares,
    export_torch_onnx,
    posed_shares,
    save_atomically,
    training_starts,
    trusted,
)
from getup_bench.agents.batch_renorm import TwoPassCrossQ
from getup_bench.agents.colored_noise import ColoredNoiseCallback
from getup_bench.eval.evaluate import TrainingStartCheck
from getup_bench.tasks.core import _to_np
from getup_bench.tasks.envs import GetUpVectorEnv
from getup_bench.tasks.spec import TaskSpec

CHECKPOINT = "checkpoint.zip"
CHECKPOINT_BUFFER = "checkpoint_buffer.pkl"


class SB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a :class:`GetUpVectorEnv` (same-step autoreset, numpy arrays)."""

    def __init__(self, env: GetUpVectorEnv):
        self.env = env
        self.render_mode = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        obs, _ = self.env.reset(seed=self._seeds[0])
        self._reset_seeds()
        self._reset_options()
        return _to_np(obs).astype(np.float32)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64)

    def step_wait(self):
        obs, rew, term, trunc, info = self.env.step(self._actions)
        term, trunc = _to_np(term).astype(bool), _to_np(trunc).astype(bool)
        dones = term | trunc
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            infos[i] = {
                "terminal_observation": _to_np(info["final_obs"][i]).astype(np.float32),
                "TimeLimit.truncated": bool(trunc[i]),
                "is_success": bool(info["is_success"][i]),
                "time_to_stand": float(info["time_to_stand"][i]),
                "robot": str(info["robot"][i]),
                "start_posture": str(info["start_posture"][i]),
                "start_source": str(info["start_source"][i]),
            }
        return _to_np(obs).astype(np.float32), _to_np(rew).astype(np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.env, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        out = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [out] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))


# --- presets ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class OffPolicyPreset:
    """Hyperparameters shared by the SB3 off-policy agents. Steps count transitions (all envs)."""

    steps: int = 600_000
    num_envs: int = 16
    net_arch: tuple[int, ...] = (256, 256)
    learning_rate: float = 3e-4
    batch_size: int = 256
    gamma: float = 0.99
    buffer_size: int = 1_000_000
    learning_starts: int = 10_000
    train_freq: int = 1  # vec-env steps between updates
    gradient_steps: int = -1  # updates per train_freq; -1: one per collected transition (UTD 1)
    n_steps: int = 1  # n-step TD targets (SB3's NStepReplayBuffer); 1: one-step
    ent_coef: str | float = "auto"
    checkpoint_every: int = 50_000  # transitions between checkpoints (model + replay buffer)
    # share of training starts drawn from the bank's near-standing states (0: the task's bank as is)
    standing_start_share: float = 0.0
    # share of training starts drawn from settled deep crouches (banks.training_posed, 512 per
    # robot, the same for every seed, cached; 0: none)
    crouch_start_share: float = 0.0
    # share of training starts drawn from settled sitting poses (banks.sit_bank, as the crouches)
    sit_start_share: float = 0.0
    # share of training starts drawn from settled leaning-back squats (banks.squat_bank)
    squat_start_share: float = 0.0
    # exploration noise with power spectrum 1/f**beta along each episode (0: SB3's white noise,
    # 1: pink; agents/colored_noise.py)
    exploration_noise_beta: float = 0.0
    # training aid: an upward force on the trunk of this share of the robot's weight while the trunk
    # is within 60 degrees of upright, decaying linearly to 0 at lift_end transitions (0: none;
    # GetUpCore.lift_share). Evaluation never has it.
    lift_share: float = 0.0
    lift_end: int = 0
    # > 0: the lift follows training success instead (LiftSchedule.on_success), off at lift_end
    lift_success: float = 0.0
    # with lift_success: one level per start posture (prone, supine, side), each lowered by the
    # success of its own episodes (LiftSchedule.by_posture)
    lift_by_posture: bool = False
    # with lift_success: only episodes from the task's own training starts count, not those from
    # crouch or sitting starts (LiftSchedule.own_starts)
    lift_own_starts: bool = False
    # with lift_success: one level per start source (own starts, crouches, seats), each lowered by
    # the success of its own episodes (LiftSchedule.by_source)
    lift_by_source: bool = False
    # with lift_success: one level per training robot, each lowered by the success of its own
    # episodes, so each robot of a multi-robot task keeps its lift as long as on its own
    # (LiftSchedule.by_robot; on one robot the same as one level)
    lift_by_robot: bool = False
    # model selection (as the paper's EvalCallback "best model"): every select_every transitions
    # and at the end, the deterministic policy from select_episodes fixed training starts per
    # training robot (TrainingStartCheck); the policy that stood from most of them is the seed's
    # policy (0: the final policy). The evaluation banks are never seen.
    select_every: int = 0
    select_episodes: int = 20

    def __post_init__(self) -> None:
        self.lift()  # refuses a lift without its end
        check_start_shares(self, "standing_start_share")
        if self.select_every < 0 or self.select_episodes < 1:
            raise AgentError(
                f"select_every={self.select_every}, select_episodes={self.select_episodes}: the "
                "selection needs select_every >= 0 (0: off) and select_episodes >= 1, e.g. "
                "--set select_every=20000"
            )

    def lift(self, robots: Sequence[str] = ()) -> LiftSchedule:
        """The lift schedule; ``robots``: the task's training robots (the levels of a lift by robot)."""
        return LiftSchedule(
            self.lift_share, self.lift_end, self.lift_success, self.lift_by_posture, self.lift_own_starts,
            self.lift_by_source, self.lift_by_robot, tuple(robots),
        )  # fmt: skip

    def kwargs(self) -> dict[str, Any]:
        return dict(
            learning_rate=self.learning_rate,
            batch_size=self.batch_size,
            gamma=self.gamma,
            buffer_size=self.buffer_size,
            learning_starts=self.learning_starts,
            train_freq=self.train_freq,
            gradient_steps=self.gradient_steps,
            n_steps=self.n_steps,
            ent_coef=self.ent_coef,
            policy_kwargs={"net_arch": list(self.net_arch)},
        )


@dataclass(frozen=True)
class CrossQPreset(OffPolicyPreset):
    policy_delay: int = 3
    adam_beta1: float = 0.5
    batch_norm_momentum: float = 0.01  # torch convention (flax momentum 0.99)
    renorm_warmup_steps: int = 100_000

    def kwargs(self) -> dict[str, Any]:
        kw = super().kwargs()
        kw["policy_delay"] = self.policy_delay
        kw["policy_kwargs"].update(
            batch_norm_momentum=self.batch_norm_momentum,
            renorm_warmup_steps=self.renorm_warmup_steps,
            optimizer_kwargs={"betas": (self.adam_beta1, 0.999)},
        )
        return kw


@dataclass(frozen=True)
class SACPreset(OffPolicyPreset):
    tau: float = 0.005

    def kwargs(self) -> dict[str, Any]:
        return {**super().kwargs(), "tau": self.tau}


@dataclass(frozen=True)
class TQCPreset(SACPreset):
    n_quantiles: int = 25
    top_quantiles_to_drop_per_net: int = 2
    n_critics: int = 2

    def kwargs(self) -> dict[str, Any]:
        kw = super().kwargs()
        kw["top_quantiles_to_drop_per_net"] = self.top_quantiles_to_drop_per_net
        kw["policy_kwargs"].update(n_quantiles=self.n_quantiles, n_critics=self.n_critics)
        return kw


# --- policies --------------------------------------------------------------------------------
class _DeterministicActor(torch.nn.Module):
    """``obs -> tanh(actor mean) * scale``: the SB3 deterministic action in env units (rad/s)."""

    def __init__(self, model: BaseAlgorithm, scale: float):
        super().__init__()
        # a fresh actor with the trained weights (deepcopy fails on cached non-leaf tensors)
        self.actor = model.policy.make_actor()
        self.actor.load_state_dict(model.actor.state_dict())
        self.actor.cpu().eval()
        self.scale = float(scale)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        mean, _, _ = self.actor.get_action_dist_params(obs)
        return torch.tanh(mean) * self.scale


class SB3Policy(Policy):
    """A trained SB3 model; ``__call__`` runs the deterministic actor on the CPU."""

    suffix = ".zip"
    algo: ClassVar[type[BaseAlgorithm]]

    def __init__(self, model: BaseAlgorithm):
        self.model = model
        low, high = model.action_space.low, model.action_space.high
        if not np.allclose(low, -high):
            raise ValueError("SB3Policy expects a symmetric action space")
        self.net = _DeterministicActor(model, float(high[0]))
        self.env_steps = int(model.num_timesteps)

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.net(torch.as_tensor(np.asarray(obs, dtype=np.float32))).numpy()

    def save(self, path: str | os.PathLike) -> Path:
        return save_atomically(path, self.model.save)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SB3Policy:
        return cls(cls.algo.load(trusted(path), device="cpu"))

    def export_onnx(self, path: str | os.PathLike) -> Path:
        return export_torch_onnx(self.net, path)


class CrossQPolicy(SB3Policy):
    algo = TwoPassCrossQ


class SACPolicy(SB3Policy):
    algo = SAC


class TQCPolicy(SB3Policy):
    algo = TQC


# --- callbacks -------------------------------------------------------------------------------
class _ProgressCallback(BaseCallback):
    def __init__(self, bar: ProgressBar):
        super().__init__()
        self.bar = bar

    def _on_step(self) -> bool:
        dones, infos = self.locals["dones"], self.locals["infos"]
        ok = np.array([infos[i]["is_success"] for i in np.flatnonzero(dones)], dtype=bool)
        self.bar.update(len(dones), ok)
        if ok.size and self.bar.window:
            self.logger.record("rollout/success_rate_100", self.bar.success_rate)
        return True


class _CheckpointCallback(BaseCallback):
    """Every ``every`` transitions: replay buffer, then model, each written atomically."""

    def __init__(self, out_dir: Path, every: int):
        super().__init__()
        self.out_dir, self.every = out_dir, every
        self.last = 0

    def _on_training_start(self) -> None:
        self.last = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last >= self.every:
            self._save()
        return True

    def _on_training_end(self) -> None:
        if self.num_timesteps > self.last:  # the final state, so `run --extend` resumes exactly here
            self._save()

    def _save(self) -> None:
        self.last = self.num_timesteps
        save_atomically(self.out_dir / CHECKPOINT_BUFFER, self.model.save_replay_buffer)
        save_atomically(self.out_dir / CHECKPOINT, self.model.save)


class LiftCallback(BaseCallback):
    """Sets the trunk lift of the training env before each step. A success-driven lift's state
    is an attribute of the model, so it is saved with each checkpoint and a resumed run goes on
    from it (a linear one follows the transitions so far)."""

    STATE = "getup_lift_state"

    def __init__(self, core, schedule: LiftSchedule):
        super().__init__()
        self.core, self.schedule = core, schedule

    def _on_training_start(self) -> None:
        if getattr(self.model, self.STATE, None) is None:
            setattr(self.model, self.STATE, self.schedule.new_state())
        self._set()

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        ended = [infos[i] for i in np.flatnonzero(dones)]
        if self.schedule.own_starts:  # posed starts (crouches, seats) do not lower the lift
            ended = [info for info in ended if info.get("start_source", "own") == "own"]
        self.schedule.record(
            getattr(self.model, self.STATE),
            [info.get("is_success", False) for info in ended],
            [info.get("start_posture") for info in ended],
            [info.get("start_source") for info in ended],
            [info.get("robot") for info in ended],
        )
        self._set()
        return True

    def _groups_of_slots(self):
        """Each slot's group index (its episode's start posture or source, or its robot)."""
        if self.schedule.by_robot:  # the schedule's robots are the core's, in its order
            return _to_np(self.core.backend.env_robot)
        return _to_np(self.core.start_posture if self.schedule.by_posture else self.core.start_source)

    def _set(self) -> None:
        state = getattr(self.model, self.STATE)
        if groups := self.schedule.groups:  # each slot's share by its episode's group
            shares = [self.schedule.at(self.num_timesteps, state, g) for g in groups]
            self.core.lift_share = np.asarray(shares)[self._groups_of_slots()]
        else:
            self.core.lift_share = self.schedule.at(self.num_timesteps, state)

    def _on_rollout_end(self) -> None:
        state = getattr(self.model, self.STATE)
        if not (groups := self.schedule.groups):
            self.logger.record("train/lift_share", self.core.lift_share)
            return
        for g in groups:
            self.logger.record(f"train/lift_share_{g}", self.schedule.at(self.num_timesteps, state, g))
            if outcomes := self.schedule.of_group(state, g)["outcomes"]:  # stood in the current window
                self.logger.record(f"train/window_stood_{g}", float(np.mean(outcomes)))


class SelectionCallback(BaseCallback):
    """At each multiple of ``every`` transitions and at the end of training: the model's deterministic policy
    on ``check`` (a :class:`~getup_bench.eval.evaluate.TrainingStartCheck`). A model that stands
    from at least as many starts as the best so far (ties: the higher mean return) is saved as
    ``selected-<steps>.zip``; later checks win ties. The history is an attribute of the model, so
    it goes with each checkpoint. Earlier selected models are removed when training ends or
    resumes (not before: a resumed run goes back to its checkpoint's choice, which it needs).
    Every check's deterministic policy is also exported to ``checks/policy-<steps>.onnx``, so
    success on robots the selection never sees can be measured along training afterwards."""

    STATE = "getup_selection_state"
    PATTERN = "selected-*.zip"
    CHECKS_DIR = "checks"
    CHECK_POLICY = "policy-{steps}.onnx"  # in CHECKS_DIR

    @classmethod
    def check_policies(cls, out_dir: Path) -> dict[int, Path]:
        """The check policies a run kept in ``out_dir``, by step (empty if none)."""
        prefix, suffix = cls.CHECK_POLICY.split("{steps}")
        found = {}
        for p in (out_dir / cls.CHECKS_DIR).glob(f"{prefix}*{suffix}"):
            steps = p.name.removeprefix(prefix).removesuffix(suffix)
            if steps.isdecimal():
                found[int(steps)] = p
        return found

    def __init__(
        self, out_dir: Path, every: int, check, policy_class: type[SB3Policy], bar: ProgressBar | None = None
    ):
        super().__init__()
        self.out_dir, self.every, self.check, self.policy_class = out_dir, every, check, policy_class
        self.bar = bar  # each check is noted beside the progress
        self.last = 0

    @property
    def state(self) -> dict[str, Any]:
        return getattr(self.model, self.STATE)

    def best(self) -> dict[str, Any] | None:
        """The check that stood most (ties: the higher mean return, then the later), if any."""
        checks = self.state["checks"]
        return max(reversed(checks), key=_selection_key) if checks else None

    def selected_file(self) -> Path | None:
        best = self.best()
        return None if best is None else self.out_dir / f"selected-{best['steps']}.zip"

    def _on_training_start(self) -> None:
        if getattr(self.model, self.STATE, None) is None:
            setattr(self.model, self.STATE, {"checks": []})
        self.last = self.num_timesteps
        self._remove_unselected()

    def _on_step(self) -> bool:
        # on the grid of multiples of `every`, wherever a resume started: a resumed run checks the
        # steps an uninterrupted one checks
        if self.num_timesteps // self.every > self.last // self.every:
            self._check()
        return True

    def _on_training_end(self) -> None:
        if not self.state["checks"] or self.state["checks"][-1]["steps"] != self.num_timesteps:
            self._check()
        self._remove_unselected()

    def _remove_unselected(self) -> None:
        keep = self.selected_file()
        for f in self.out_dir.glob(self.PATTERN):
            if f != keep:
                f.unlink()
                f.with_name(f.name + ".sha256").unlink(missing_ok=True)

    def _check(self) -> None:
        self.last = self.num_timesteps
        # the check must not move training's random streams: a run with selection trains the same
        # model as one without
        with torch.random.fork_rng(devices=[]):
            policy = self.policy_class(self.model)
            score = {"steps": int(self.num_timesteps), **self.check(policy)}
            policy.export_onnx(self.out_dir / self.CHECKS_DIR / self.CHECK_POLICY.format(steps=score["steps"]))
        self.state["checks"].append(score)
        self.logger.record("eval/training_starts_stood", score["stood"] / score["episodes"])
        best = self.best()
        if best is score:
            save_atomically(self.selected_file(), self.model.save)
        if self.bar is not None:
            self.bar.note(str(CheckLine(score["steps"], score["stood"], score["episodes"], best["stood"], best["steps"])))


def _selection_key(check: dict[str, Any]) -> tuple[int, float]:
    return check["stood"], check["mean_return"]


# --- agents ----------------------------------------------------------------------------------
class SB3Agent(Agent):
    """Common training loop of the SB3 off-policy agents (CPU physics; networks on ``device``)."""

    algo: ClassVar[type[BaseAlgorithm]]

    def train(
        self,
        spec: TaskSpec,
        steps: int,
        seed: int,
        out_dir: str | os.PathLike,
        *,
        backend: str = "mujoco",
        device: str | None = None,
        num_envs: int | None = None,
        preset: str | None = None,
        progress: bool = True,
        resume: bool = True,
        train_bank_size: int | None = None,
    ) -> Policy:
        self.check_backend(backend)
        p = self.preset(preset)
        # Small MLPs: one torch thread is as fast on a free machine and far faster on a busy one.
        torch.set_num_threads(int(os.environ.get("GETUP_BENCH_TORCH_THREADS", "1")))
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        n = num_envs or p.num_envs
        env = GetUpVectorEnv(spec, num_envs=n, seed=seed, **training_starts(spec, train_bank_size, p.standing_start_share, posed_shares(p)))
        venv = VecMonitor(SB3VecEnv(env))
        torch_device = device or "cpu"
        ckpt = out / CHECKPOINT
        if resume and ckpt.exists():
            model = self.algo.load(trusted(ckpt), env=venv, device=torch_device, tensorboard_log=str(out / "tb"))
            if (out / CHECKPOINT_BUFFER).exists():
                model.load_replay_buffer(trusted(out / CHECKPOINT_BUFFER))
            resumed = True
        else:
            model = self.algo(
                "MlpPolicy",
                venv,
                seed=seed,
                device=torch_device,
                tensorboard_log=str(out / "tb"),
                verbose=0,
                **p.kwargs(),
            )
            resumed = False
        bar = ProgressBar(steps, f"{self.name} seed {seed}", progress, initial=model.num_timesteps)
        callbacks = [_ProgressCallback(bar), _CheckpointCallback(out, p.checkpoint_every)]
        if p.exploration_noise_beta:
            episode = env.core.sem.max_steps
            callbacks.append(
                ColoredNoiseCallback(p.exploration_noise_beta, episode, seed + model.num_timesteps)
            )
        if p.lift_share:
            callbacks.append(LiftCallback(env.core, p.lift(env.core.robot_names.tolist())))
        selection = None
        if p.select_every:
            check = TrainingStartCheck(spec, p.select_episodes, train_bank_size)
            selection = SelectionCallback(out, p.select_every, check, self.policy_class, bar)
            callbacks.insert(1, selection)  # before the checkpoint, which then records the check
        try:
            model.learn(
                max(0, steps - model.num_timesteps),
                callback=callbacks,
                reset_num_timesteps=not resumed,
                tb_log_name=self.name,
            )
        finally:
            bar.close()
            venv.close()
            if selection is not None:
                selection.check.close()
        if selection is None:
            return self.policy_class(model)
        chosen = self.policy_class(self.algo.load(trusted(selection.selected_file()), device="cpu"))
        chosen.env_steps = int(model.num_timesteps)  # the training spent, not the chosen model's age
        chosen.selection = {
            "selected_steps": selection.best()["steps"],
            "every": p.select_every,
            "episodes_per_robot": p.select_episodes,
            "checks": selection.state["checks"],
        }
        return chosen


_CROSSQ_FAST = CrossQPreset(
    steps=60_000,
    num_envs=4,
    net_arch=(256, 256),
    learning_rate=1e-3,
    buffer_size=200_000,
    learning_starts=2_000,
    train_freq=1,
    gradient_steps=1,  # one update per vec-step (4 transitions): UTD 0.25, CPU-friendly
    renorm_warmup_steps=10_000,
    checkpoint_every=20_000,
)

# the CPU recipe (docs/results.md): `fast` for 300k transitions with the success-driven trunk lift
# and the selection of the policy on training starts; one core per seed
_CROSSQ_CPU = dataclasses.replace(
    _CROSSQ_FAST, steps=300_000, lift_share=0.6, lift_end=200_000, lift_success=0.5,
    select_every=20_000, select_episodes=20,
)  # fmt: skip
# `cpu` with a fifth of the training episodes each started in a settled deep crouch, seat and
# leaning-back squat (postures a rise passes through), and the lift lowered only by the task's own
# starts; evaluation never sees posed starts
_CROSSQ_CPU_RISE = dataclasses.replace(
    _CROSSQ_CPU, crouch_start_share=0.2, sit_start_share=0.2, squat_start_share=0.2, lift_own_starts=True
)


class CrossQAgent(SB3Agent):
    """CrossQ (sb3-contrib): the paper's algorithm (uhg-spec §12)."""

    name = "crossq"
    algo = TwoPassCrossQ  # sb3-contrib's CrossQ, its BatchRenorm's batch variance faster on CPU
    policy_class = CrossQPolicy
    default_preset = "paper"
    presets: ClassVar[dict[str, Any]] = {
        "paper": CrossQPreset(
            steps=600_000,
            num_envs=16,
            net_arch=(512, 512, 256),
            learning_rate=1e-3,
            batch_size=256,
            gamma=0.99,
            buffer_size=1_000_000,
            learning_starts=100_000,
            train_freq=4,
            gradient_steps=512,
            policy_delay=3,
            checkpoint_every=50_000,
        ),
        "fast": _CROSSQ_FAST,
        "cpu": _CROSSQ_CPU,
        "cpu-rise": _CROSSQ_CPU_RISE,
    }


# SAC and TQC share their budgets: the paper's 600k transitions, and a small CPU smoke budget.
_OFF_POLICY_DEFAULT = {"steps": 600_000, "num_envs": 16, "net_arch": (256, 256), "learning_starts": 10_000}
_OFF_POLICY_FAST = {
    "steps": 60_000,
    "num_envs": 8,
    "net_arch": (256, 256),
    "learning_rate": 1e-3,
    "buffer_size": 200_000,
    "learning_starts": 2_000,
    "checkpoint_every": 20_000,
}


class SACAgent(SB3Agent):
    """Soft Actor-Critic (SB3)."""

    name = "sac"
    algo = SAC
    policy_class = SACPolicy
    default_preset = "default"
    presets: ClassVar[dict[str, Any]] = {
        "default": SACPreset(**_OFF_POLICY_DEFAULT),
        "fast": SACPreset(**_OFF_POLICY_FAST),
    }


class TQCAgent(SB3Agent):
    """Truncated Quantile Critics (sb3-contrib)."""

    name = "tqc"
    algo = TQC
    policy_class = TQCPolicy
    default_preset = "default"
    presets: ClassVar[dict[str, Any]] = {
        "default": TQCPreset(**_OFF_POLICY_DEFAULT),
        "fast": TQCPreset(**_OFF_POLICY_FAST),
    }
