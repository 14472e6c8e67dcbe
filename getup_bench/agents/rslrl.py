"""PPO through rsl-rl 5.x (``OnPolicyRunner``) on the batched task, CPU (MuJoCo) or GPU (Warp).

:class:`RslRlVecEnv` wraps :class:`~getup_bench.tasks.core.GetUpCore` as an rsl-rl ``VecEnv``:
observations are a ``TensorDict`` with one group ``"policy"`` (27 floats), finished episodes reset
in the same step, ``extras["time_outs"]`` marks truncations (PPO bootstraps them) and
``extras["log"]`` carries the episode success rate and time-to-stand of the episodes that ended.

Action convention: the Gaussian policy acts in normalized units; the env applies
``2*pi * clip(raw, -1, 1)`` rad/s. The deterministic policy (and its ONNX export) is
``2*pi * clip(mean, -1, 1)`` rad/s, so an exported PPO policy needs no ``--action-scale``.
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import resolve_class
from tensordict import TensorDict

from getup_bench.agents.base import (
    ACT_DIM,
    OBS_DIM,
    VMAX,
    Agent,
    LiftSchedule,
    Policy,
    ProgressBar,
    check_start_shares,
    export_torch_onnx,
    posed_shares,
    save_atomically,
    time_limit,
    training_starts,
    trusted,
)
from getup_bench.tasks.core import GetUpCore
from getup_bench.tasks.envs import make_core
from getup_bench.tasks.spec import TaskSpec


class RslRlVecEnv(VecEnv):
    """rsl-rl ``VecEnv`` over a :class:`GetUpCore` (torch tensors on the backend's device)."""

    def __init__(
        self, core: GetUpCore, task_id: str, reward_scale: float = 1.0, lift: LiftSchedule | None = None
    ):
        self.core = core
        self.lift = lift or LiftSchedule()
        self.transitions = 0  # stepped so far (a resumed run sets it), for the lift's schedule
        self.reward_scale = reward_scale
        self.num_envs = core.backend.num_envs
        self.num_actions = ACT_DIM
        self.max_episode_length = int(core.sem.max_steps)
        self.step_dt = float(core.sem.control_dt)  # rsl-rl's RND scales its weight by this
        self._torch_backend = core.xp.__name__.endswith("torch")
        self.device = torch.device(core.backend.device if self._torch_backend else "cpu")
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self.cfg = {"task": task_id, "backend": core.backend.name, "num_envs": self.num_envs}
        self.finished: list[torch.Tensor] = []  # success flags of ended episodes (for progress)
        self._obs = self._tensor(core.reset(np.arange(self.num_envs)))

    def _tensor(self, x: Any) -> torch.Tensor:
        t = x if isinstance(x, torch.Tensor) else torch.from_numpy(np.asarray(x))
        return t.to(self.device, torch.float32)

    def _mask(self, x: Any) -> torch.Tensor:
        t = x if isinstance(x, torch.Tensor) else torch.from_numpy(np.asarray(x))
        return t.to(self.device).bool()

    @property
    def unwrapped(self) -> RslRlVecEnv:
        return self

    def get_observations(self) -> TensorDict:
        return TensorDict({"policy": self._obs}, batch_size=[self.num_envs], device=self.device)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        act = actions.clamp(-1.0, 1.0) * VMAX
        if self.lift.share:
            self.core.lift_share = self.lift.at(self.transitions)
        self.transitions += self.num_envs
        res = self.core.step(act.double() if self._torch_backend else act.double().cpu().numpy())
        obs, rew = self._tensor(res.obs), self._tensor(res.reward) * self.reward_scale
        term, trunc = self._mask(res.terminated), self._mask(res.truncated)
        done = term | trunc
        self.episode_length_buf += 1
        extras: dict[str, Any] = {"time_outs": trunc.float()}
        ids = torch.nonzero(done).flatten()  # the step's one wait for the device
        if ids.numel():
            # Read the ended episodes before queueing the reset, so that the masked select below
            # finds the queue empty; their flags stay on the device until the progress bar reads them.
            success = self._mask(res.success)[ids]
            tts = self._tensor(res.time_to_stand)[ids][success]
            extras["log"] = {"Episode/success_rate": success.float()}
            if tts.numel():
                extras["log"]["Episode/time_to_stand_s"] = tts
            self.finished.append(success)
            fresh = self.core.reset(ids if self._torch_backend else ids.cpu().numpy())
            obs[ids] = self._tensor(fresh)
            self.episode_length_buf[ids] = 0
        self._obs = obs
        return self.get_observations(), rew, done.long(), extras

    def close(self) -> None:
        self.core.close()


# --- presets ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class PPOPreset:
    """rsl-rl PPO hyperparameters. ``steps`` counts transitions (all envs)."""

    steps: int = 2_000_000
    num_envs: int = 64
    backend: str = "mujoco"
    device: str = "cpu"
    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    learning_rate: float = 1e-3
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    entropy_coef: float = 0.005
    gamma: float = 0.99
    lam: float = 0.95
    clip_param: float = 0.2
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    use_clipped_value_loss: bool = True
    # PPO learns from reward * reward_scale; the optimal policy is unchanged (and advantages are
    # normalized per batch), but the critic's targets, about r/(1 - gamma), stay O(10) instead of
    # O(100-1000), which an MLP head with lr 1e-3 reaches in tens of iterations instead of hundreds.
    reward_scale: float = 1.0
    # Curiosity bonus: rsl-rl's Random Network Distillation (Burda et al. 2018) on the policy
    # observation, weight per second of simulated time (rsl-rl multiplies it by the 0.05 s step;
    # intrinsic rewards normalized). 0 turns it off. Meant to reach states the extrinsic reward
    # barely prefers, such as standing over sitting upright (docs/task-v0.md).
    rnd_weight: float = 0.0
    hidden_dims: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    obs_normalization: bool = True
    init_std: float = 0.5  # in normalized action units (x 2*pi rad/s)
    # Scale of the actor's output layer at initialization; 0.01 starts the policy near the zero
    # (hold) action, as recommended by Andrychowicz et al. 2021 ("What matters in on-policy RL").
    actor_output_scale: float = 1.0
    save_interval: int = 50  # iterations between checkpoints
    time_limit_s: float | None = None  # stop after the iteration that crosses this wall time
    # training aid (agents.base.LiftSchedule): an upward force on the trunk of this share of the
    # weight while the trunk is within 60 degrees of upright, falling to 0 at lift_end transitions
    lift_share: float = 0.0
    lift_end: int = 0
    # share of training starts drawn from settled deep crouches (agents.base.training_starts)
    crouch_start_share: float = 0.0
    sit_start_share: float = 0.0  # of settled sitting poses (agents.base.training_starts)
    squat_start_share: float = 0.0  # of settled leaning-back squats (agents.base.training_starts)
    action_convention: str = field(default="2*pi*clip(raw,-1,1)", compare=False)

    def actor_cfg(self) -> dict[str, Any]:
        return {
            "class_name": "MLPModel",
            "hidden_dims": list(self.hidden_dims),
            "activation": self.activation,
            "obs_normalization": self.obs_normalization,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std},
        }

    def runner_cfg(self) -> dict[str, Any]:
        critic = self.actor_cfg()
        del critic["distribution_cfg"]
        groups = {"actor": ["policy"], "critic": ["policy"]}
        rnd = None
        if self.rnd_weight > 0:
            groups["rnd_state"] = ["policy"]
            rnd = {
                "weight": self.rnd_weight,
                "num_outputs": 16,
                "predictor_hidden_dims": [256, 128],
                "target_hidden_dims": [256, 128],
                "state_normalization": True,
                "reward_normalization": True,
                "learning_rate": 1e-3,
            }
        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": self.save_interval,
            "obs_groups": groups,
            "logger": "tensorboard",
            "check_for_nan": True,
            "algorithm": {
                "class_name": "PPO",
                "num_learning_epochs": self.num_learning_epochs,
                "num_mini_batches": self.num_mini_batches,
                "learning_rate": self.learning_rate,
                "schedule": self.schedule,
                "desired_kl": self.desired_kl,
                "entropy_coef": self.entropy_coef,
                "gamma": self.gamma,
                "lam": self.lam,
                "clip_param": self.clip_param,
                "value_loss_coef": self.value_loss_coef,
                "max_grad_norm": self.max_grad_norm,
                "use_clipped_value_loss": self.use_clipped_value_loss,
                "rnd_cfg": rnd,
            },
            "actor": self.actor_cfg(),
            "critic": critic,
        }


# --- policy ----------------------------------------------------------------------------------
def _build_actor(actor_cfg: dict[str, Any]) -> torch.nn.Module:
    cls, kw = resolve_class(actor_cfg)
    obs = TensorDict({"policy": torch.zeros(1, OBS_DIM)}, batch_size=[1])
    return cls(obs, {"actor": ["policy"]}, "actor", ACT_DIM, **kw)


class _DeterministicPPO(torch.nn.Module):
    """``obs -> 2*pi * clip(mean, -1, 1)``: normalizer, MLP and the distribution's mean."""

    def __init__(self, actor: torch.nn.Module):
        super().__init__()
        self.obs_normalizer = copy.deepcopy(actor.obs_normalizer).cpu()
        self.mlp = copy.deepcopy(actor.mlp).cpu()
        self.head = actor.distribution.as_deterministic_output_module()
        self.eval()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.mlp(self.obs_normalizer(obs))).clamp(-1.0, 1.0) * VMAX


class PPOPolicy(Policy):
    """A trained rsl-rl actor (weights + config, loaded with ``torch.load(weights_only=True)``)."""

    suffix = ".pt"

    def __init__(self, actor: torch.nn.Module, actor_cfg: dict[str, Any], env_steps: int | None = None):
        self.actor_cfg = actor_cfg
        self.state_dict = {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()}
        self.net = _DeterministicPPO(actor)
        self.env_steps = env_steps

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.net(torch.as_tensor(np.asarray(obs, dtype=np.float32))).numpy()

    def save(self, path: str | os.PathLike) -> Path:
        data = {"actor_cfg": self.actor_cfg, "actor_state_dict": self.state_dict, "env_steps": self.env_steps}
        return save_atomically(path, lambda f: torch.save(data, f))

    @classmethod
    def load(cls, path: str | os.PathLike) -> PPOPolicy:
        data = torch.load(trusted(path), map_location="cpu", weights_only=True)
        actor = _build_actor(data["actor_cfg"])
        actor.load_state_dict(data["actor_state_dict"])
        return cls(actor, data["actor_cfg"], data.get("env_steps"))

    def export_onnx(self, path: str | os.PathLike) -> Path:
        return export_torch_onnx(self.net, path)


# --- runner ----------------------------------------------------------------------------------
class _TimeUp(Exception):
    """Raised after an iteration once the preset's wall-time limit has passed."""


class _Runner(OnPolicyRunner):
    """OnPolicyRunner whose checkpoints are written atomically and count completed iterations."""

    def save(self, path: str, infos: dict | None = None) -> None:
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = {"completed_iterations": self.current_learning_iteration + 1, **(infos or {})}
        save_atomically(path, lambda f: torch.save(saved, f))


def _latest_checkpoint(out: Path) -> Path | None:
    found = [
        (int(m.group(1)), p)
        for p in out.glob("model_*.pt")
        if (m := re.fullmatch(r"model_(\d+)\.pt", p.name))
    ]
    return max(found)[1] if found else None


class PPOAgent(Agent):
    """PPO (rsl-rl 5.x), for massively parallel simulation on the Warp backend (or CPU)."""

    name = "ppo"
    policy_class = PPOPolicy
    default_preset = "fast"
    backends = ("mujoco", "warp")
    presets: ClassVar[dict[str, Any]] = {
        "fast": PPOPreset(
            steps=200_000, num_envs=16, num_steps_per_env=64, hidden_dims=(256, 128), save_interval=20
        ),
        "gpu": PPOPreset(
            steps=500_000_000,  # an upper bound: time_limit_s ends the run
            num_envs=4096,
            backend="warp",
            device="cuda",
            num_steps_per_env=24,
            num_mini_batches=4,
            num_learning_epochs=5,
            learning_rate=1e-3,
            entropy_coef=0.005,
            # gamma 0.998 + reward_scale 0.05 + use_clipped_value_loss False was tried on an H100
            # and learned far less in the same time (docs/results.md); the defaults stay.
            hidden_dims=(512, 256, 128),
            save_interval=100,
            time_limit_s=600.0,
        ),
    }

    def hyperparameters(self, preset: str | None, num_envs: int | None = None) -> dict[str, Any]:
        hp = super().hyperparameters(preset, num_envs)
        p = self.preset(preset)
        hp["runner_cfg"] = p.runner_cfg()
        return hp

    def train(
        self,
        spec: TaskSpec,
        steps: int,
        seed: int,
        out_dir: str | os.PathLike,
        *,
        backend: str | None = None,
        device: str | None = None,
        num_envs: int | None = None,
        preset: str | None = None,
        progress: bool = True,
        resume: bool = True,
        train_bank_size: int | None = None,
    ) -> Policy:
        started = time.monotonic()
        p = self.preset(preset)
        lift = LiftSchedule(p.lift_share, p.lift_end)
        check_start_shares(p)
        backend, device = self.backend_and_device(p, backend, device)
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        n = num_envs or p.num_envs
        per_iter = n * p.num_steps_per_env
        iterations = math.ceil(steps / per_iter)  # 0 steps: the untrained policy, as for CrossQ
        torch.manual_seed(seed)
        _, core = make_core(
            spec,
            n,
            backend=backend,
            device=None if backend == "mujoco" else device,
            seed=seed,
            **training_starts(spec, train_bank_size, posed=posed_shares(p)),
        )
        env = RslRlVecEnv(core, spec.id, reward_scale=p.reward_scale, lift=lift)
        # rsl-rl prints a block per iteration: it goes to rsl_rl.log, the progress bar to stderr
        with open(out / "rsl_rl.log", "a", encoding="utf-8") as log, contextlib.redirect_stdout(log):
            try:
                actor, completed = self._learn(env, p, out, iterations, seed, progress, resume, started)
            finally:
                env.close()
        return PPOPolicy(actor, p.actor_cfg(), env_steps=completed * per_iter)

    @staticmethod
    def _learn(
        env: RslRlVecEnv,
        p: PPOPreset,
        out: Path,
        iterations: int,
        seed: int,
        progress: bool,
        resume: bool,
        started: float,
    ) -> tuple[torch.nn.Module, int]:
        """Run (or resume) the iterations; returns the actor and the completed iteration count."""
        per_iter = env.num_envs * p.num_steps_per_env
        runner = _Runner(env, p.runner_cfg(), log_dir=str(out), device=str(env.device))
        done = 0
        ckpt = _latest_checkpoint(out) if resume else None
        if ckpt is None and p.actor_output_scale != 1.0:
            last = [m for m in runner.alg.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
            with torch.no_grad():
                last.weight.mul_(p.actor_output_scale)
                last.bias.zero_()
        if ckpt is not None:
            infos = runner.load(str(trusted(ckpt)), map_location=str(env.device)) or {}
            done = int(infos.get("completed_iterations", runner.current_learning_iteration + 1))
            runner.current_learning_iteration = done
        env.transitions = done * per_iter
        bar = ProgressBar(iterations * per_iter, f"ppo seed {seed}", progress, initial=done * per_iter)
        log_iteration = runner.logger.log
        completed = [done]
        limit = time_limit(p)

        def log_and_advance(*args, **kwargs) -> None:
            log_iteration(*args, **kwargs)
            ended = torch.cat(env.finished).cpu().numpy() if env.finished else None
            env.finished.clear()
            bar.update(per_iter, ended)
            completed[0] += 1
            if limit is not None and time.monotonic() - started > limit:
                raise _TimeUp

        runner.logger.log = log_and_advance
        try:
            if iterations > done:
                runner.learn(iterations - done)
        except _TimeUp:
            runner.save(str(out / f"model_{runner.current_learning_iteration}.pt"))
            runner.logger.stop_logging_writer()
        finally:
            bar.close()
        return runner.get_inference_policy("cpu"), completed[0]
