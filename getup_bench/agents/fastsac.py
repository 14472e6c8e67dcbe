"""``fastsac``: soft actor-critic for thousands of parallel worlds, everything on one torch device.

The FastTD3 / FastSAC recipe (Seo et al. 2025): many parallel environments, a replay buffer on
the GPU, large batches and several updates per vector step, observation normalization, the
environment never leaving the device (the Warp backend hands torch tensors through). The critic
is SAC's (twin Q with Polyak-averaged targets and LayerNorm) or, with ``critic="crossq"``,
CrossQ's (BatchRenorm, no target network, the current and next batch through one forward pass).

Written here rather than taken from a library: SB3's off-policy loop keeps numpy buffers on the
host and steps one env batch per update call, and torchrl / skrl would add their env and buffer
abstractions around a loop that is ~150 lines of torch; the BatchRenorm layer is sb3-contrib's.
On the CPU backend the same code runs with numpy physics and torch on the CPU (tested in CI).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from getup_bench.agents.base import (
    ACT_DIM,
    OBS_DIM,
    VMAX,
    Agent,
    AgentError,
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
from getup_bench.tasks.envs import make_core
from getup_bench.tasks.spec import TaskSpec

CHECKPOINT = "fastsac.pt"
LOG_STD = (-5.0, 2.0)


@dataclass(frozen=True)
class FastSACPreset:
    """Steps count transitions (all worlds). ``updates_per_step``: gradient steps per vector step."""

    steps: int = 50_000_000
    num_envs: int = 1024
    backend: str = "warp"
    device: str = "cuda"
    critic: str = "sac"  # "sac" (target networks) | "crossq" (BatchRenorm, no target)
    actor_hidden: tuple[int, ...] = (512, 256, 128)
    critic_hidden: tuple[int, ...] = (1024, 512, 256)
    batch_size: int = 8192
    buffer_steps: int = 1024  # vector steps kept per world (capacity = buffer_steps * num_envs)
    learning_starts: int = 16  # vector steps of uniform random actions before learning
    updates_per_step: int = 4
    policy_delay: int = 2
    gamma: float = 0.99
    tau: float = 0.05
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-4
    alpha_init: float = 0.1
    target_entropy: float = -float(ACT_DIM)
    renorm_warmup_steps: int = 2000
    checkpoint_every: int = 2_000_000  # transitions
    time_limit_s: float | None = 600.0
    # training aid (agents.base.LiftSchedule): an upward force on the trunk of this share of the
    # weight while the trunk is within 60 degrees of upright, falling to 0 at lift_end transitions
    lift_share: float = 0.0
    lift_end: int = 0
    # share of training starts drawn from settled deep crouches (agents.base.training_starts)
    crouch_start_share: float = 0.0
    sit_start_share: float = 0.0  # of settled sitting poses (agents.base.training_starts)
    squat_start_share: float = 0.0  # of settled leaning-back squats (agents.base.training_starts)

    def check(self) -> None:
        LiftSchedule(self.lift_share, self.lift_end)
        check_start_shares(self)
        if self.critic not in ("sac", "crossq"):
            raise AgentError(f"fastsac critic must be 'sac' or 'crossq', got {self.critic!r}")
        if self.buffer_steps < 2 or self.batch_size < 2:
            raise AgentError("fastsac needs buffer_steps >= 2 and batch_size >= 2")


def _mlp(sizes: list[int], norm: str | None, warmup: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    if norm == "crossq":
        from sb3_contrib.common.torch_layers import BatchRenorm1d

        layers.append(BatchRenorm1d(sizes[0], warmup_steps=warmup))
    for a, b in zip(sizes[:-2], sizes[1:-1], strict=True):
        layers.append(nn.Linear(a, b))
        if norm == "sac":
            layers.append(nn.LayerNorm(b))
        elif norm == "crossq":
            from sb3_contrib.common.torch_layers import BatchRenorm1d

            layers.append(BatchRenorm1d(b, warmup_steps=warmup))
        layers.append(nn.ReLU())
    layers.append(nn.Linear(sizes[-2], sizes[-1]))
    return nn.Sequential(*layers)


class Normalizer(nn.Module):
    """Running mean and variance of the observations (updated from collected batches only)."""

    def __init__(self, dim: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.tensor(1e-4))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        n = x.shape[0]
        mean, var = x.mean(0), x.var(0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta**2 * self.count * n / total) / total
        self.count = total

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return ((x - self.mean) / torch.sqrt(self.var + 1e-8)).clamp(-10.0, 10.0)


class Actor(nn.Module):
    def __init__(self, hidden: tuple[int, ...]):
        super().__init__()
        self.norm = Normalizer(OBS_DIM)
        self.net = _mlp([OBS_DIM, *hidden, 2 * ACT_DIM], None, 0)

    def dist(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        # slices, not chunk: the exported graph then keeps its static action width
        out = self.net(self.norm(obs))
        return out[..., :ACT_DIM], out[..., ACT_DIM:].clamp(*LOG_STD)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A squashed Gaussian sample in [-1, 1] and its log-probability."""
        mean, log_std = self.dist(obs)
        u = mean + torch.randn_like(mean) * log_std.exp()
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        logp = logp - torch.log(1 - a.pow(2) + 1e-6).sum(-1)
        return a, logp


class DeterministicActor(nn.Module):
    """``obs -> tanh(mean) * 2*pi`` (rad/s), normalizer included: what is evaluated and exported."""

    def __init__(self, actor: Actor):
        super().__init__()
        self.actor = actor

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.actor.dist(obs)[0]) * VMAX


class Critic(nn.Module):
    def __init__(self, hidden: tuple[int, ...], kind: str, warmup: int):
        super().__init__()
        self.qs = nn.ModuleList(_mlp([OBS_DIM + ACT_DIM, *hidden, 1], kind, warmup) for _ in range(2))

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        x = torch.cat([obs, act], -1)
        return torch.stack([q(x).squeeze(-1) for q in self.qs])  # [2, B]


class FastSACPolicy(Policy):
    """A trained fastsac actor (weights and sizes, loaded with ``torch.load(weights_only=True)``)."""

    suffix = ".pt"

    def __init__(self, actor: Actor, hidden: tuple[int, ...], env_steps: int | None = None):
        self.hidden = tuple(hidden)
        self.net = DeterministicActor(actor).cpu().eval()
        self.env_steps = env_steps

    @torch.no_grad()
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.net(torch.as_tensor(np.asarray(obs, dtype=np.float32))).numpy()

    def save(self, path: str | os.PathLike) -> Path:
        data = {"hidden": list(self.hidden), "actor": self.net.actor.state_dict(), "env_steps": self.env_steps}
        return save_atomically(path, lambda f: torch.save(data, f))

    @classmethod
    def load(cls, path: str | os.PathLike) -> FastSACPolicy:
        data = torch.load(trusted(path), map_location="cpu", weights_only=True)
        actor = Actor(tuple(data["hidden"]))
        actor.load_state_dict(data["actor"])
        return cls(actor, tuple(data["hidden"]), data.get("env_steps"))

    def export_onnx(self, path: str | os.PathLike) -> Path:
        return export_torch_onnx(self.net, path)


class Learner:
    """Networks, optimizers and the device-resident replay buffer of one training run."""

    def __init__(self, p: FastSACPreset, n: int, device: torch.device):
        self.p, self.n, self.device = p, n, device
        self.actor = Actor(p.actor_hidden).to(device)
        self.critic = Critic(p.critic_hidden, p.critic, p.renorm_warmup_steps).to(device)
        self.target = None
        if p.critic == "sac":
            self.target = Critic(p.critic_hidden, "sac", 0).to(device)
            self.target.load_state_dict(self.critic.state_dict())
        self.log_alpha = torch.tensor(math.log(p.alpha_init), device=device, requires_grad=True)
        betas = (0.5, 0.999) if p.critic == "crossq" else (0.9, 0.999)
        self.opt_actor = torch.optim.Adam(self.actor.net.parameters(), lr=p.actor_lr, betas=betas)
        self.opt_critic = torch.optim.Adam(self.critic.parameters(), lr=p.critic_lr, betas=betas)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=p.alpha_lr)
        cap = p.buffer_steps
        z = lambda *shape: torch.zeros(cap, n, *shape, device=device)  # noqa: E731
        self.obs, self.act, self.rew, self.next_obs, self.term = z(OBS_DIM), z(ACT_DIM), z(), z(OBS_DIM), z()
        self.filled, self.pos, self.updates = 0, 0, 0

    def store(self, obs, act, rew, next_obs, term) -> None:
        i = self.pos
        self.obs[i], self.act[i], self.rew[i], self.next_obs[i], self.term[i] = obs, act, rew, next_obs, term
        self.pos = (i + 1) % self.p.buffer_steps
        self.filled = min(self.filled + 1, self.p.buffer_steps)

    def _batch(self):
        t = torch.randint(0, self.filled, (self.p.batch_size,), device=self.device)
        e = torch.randint(0, self.n, (self.p.batch_size,), device=self.device)
        return self.obs[t, e], self.act[t, e], self.rew[t, e], self.next_obs[t, e], self.term[t, e]

    def update(self) -> dict[str, float]:
        p = self.p
        obs, act, rew, nxt, term = self._batch()
        alpha = self.log_alpha.exp().detach()
        norm = self.actor.norm
        o, no = norm(obs), norm(nxt)
        with torch.no_grad():
            next_act, next_logp = self.actor.sample(nxt)
        if p.critic == "crossq":  # one pass over (s, a) and (s', a') so BatchRenorm sees both
            self.critic.train()
            q_all = self.critic(torch.cat([o, no]), torch.cat([act, next_act]))
            q, q_next = q_all[:, : len(o)], q_all[:, len(o) :].detach()
        else:
            q = self.critic(o, act)
            with torch.no_grad():
                q_next = self.target(no, next_act)
        target = (rew + p.gamma * (1 - term) * (q_next.min(0).values - alpha * next_logp)).detach()
        critic_loss = ((q - target) ** 2).mean()
        self.opt_critic.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.opt_critic.step()
        self.updates += 1
        out = {"critic_loss": float(critic_loss.detach())}
        if self.updates % p.policy_delay == 0:
            if p.critic == "crossq":
                self.critic.eval()
            a, logp = self.actor.sample(obs)
            actor_loss = (alpha * logp - self.critic(o, a).min(0).values).mean()
            self.opt_actor.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.opt_actor.step()
            alpha_loss = -(self.log_alpha * (logp.detach() + p.target_entropy)).mean()
            self.opt_alpha.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.opt_alpha.step()
            out["actor_loss"] = float(actor_loss.detach())
        if self.target is not None:
            with torch.no_grad():
                for t, s in zip(self.target.parameters(), self.critic.parameters(), strict=True):
                    t.lerp_(s, p.tau)
        return out

    def state(self, env_steps: int) -> dict[str, Any]:
        return {
            "env_steps": env_steps,
            "updates": self.updates,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "target": None if self.target is None else self.target.state_dict(),
            "log_alpha": self.log_alpha.detach().cpu(),
            "opt": [o.state_dict() for o in (self.opt_actor, self.opt_critic, self.opt_alpha)],
        }

    def load_state(self, s: dict[str, Any]) -> int:
        self.actor.load_state_dict(s["actor"])
        self.critic.load_state_dict(s["critic"])
        if self.target is not None and s["target"] is not None:
            self.target.load_state_dict(s["target"])
        with torch.no_grad():
            self.log_alpha.copy_(s["log_alpha"].to(self.device))
        for o, st in zip((self.opt_actor, self.opt_critic, self.opt_alpha), s["opt"], strict=True):
            o.load_state_dict(st)
        self.updates = int(s["updates"])
        return int(s["env_steps"])


class FastSACAgent(Agent):
    """SAC (or a CrossQ critic) over thousands of parallel worlds, replay buffer on the device."""

    name = "fastsac"
    policy_class = FastSACPolicy
    default_preset = "gpu"
    backends = ("mujoco", "warp")
    presets: ClassVar[dict[str, Any]] = {
        "gpu": FastSACPreset(),
        "gpu-crossq": FastSACPreset(critic="crossq", batch_size=4096),
        "cpu": FastSACPreset(
            steps=200_000, num_envs=16, backend="mujoco", device="cpu", actor_hidden=(256, 256),
            critic_hidden=(256, 256), batch_size=256, buffer_steps=12_500, learning_starts=125,
            updates_per_step=4, checkpoint_every=50_000, time_limit_s=None,
        ),  # fmt: skip
    }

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
        p.check()
        backend, device = self.backend_and_device(p, backend, device)
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        n = num_envs or p.num_envs
        torch.manual_seed(seed)
        _, core = make_core(spec, n, backend=backend, device=None if backend == "mujoco" else device,
                            seed=seed, **training_starts(spec, train_bank_size, posed=posed_shares(p)))  # fmt: skip
        on_device = core.xp.__name__.endswith("torch")
        dev = torch.device(core.backend.device if on_device else "cpu")
        tensor = lambda x: (x if isinstance(x, torch.Tensor) else torch.from_numpy(np.asarray(x))).to(dev, torch.float32)  # noqa: E731
        learner = Learner(p, n, dev)
        done_steps = 0
        ckpt = out / CHECKPOINT
        if resume and ckpt.exists():  # networks and optimizers resume; the replay buffer refills
            done_steps = learner.load_state(torch.load(trusted(ckpt), map_location=dev, weights_only=True))
        explore = 0 if done_steps else p.learning_starts  # vector steps of uniform random actions
        vec_steps = math.ceil(max(0, steps - done_steps) / n)
        bar = ProgressBar(max(steps, done_steps), f"fastsac seed {seed}", progress, initial=done_steps)
        limit, last_ckpt = time_limit(p), done_steps
        obs = tensor(core.reset(np.arange(n)))
        lift = LiftSchedule(p.lift_share, p.lift_end)
        try:
            for t in range(vec_steps):
                core.lift_share = lift.at(done_steps)
                with torch.no_grad():
                    if t < explore:
                        act = torch.rand(n, ACT_DIM, device=dev) * 2 - 1
                    else:
                        act = learner.actor.sample(obs)[0]
                res = core.step((act.double() * VMAX) if on_device else (act.double() * VMAX).cpu().numpy())
                nxt, rew = tensor(res.obs), tensor(res.reward)
                term = tensor(res.terminated)
                done = term.bool() | tensor(res.truncated).bool()
                learner.actor.norm.update(obs)
                learner.store(obs, act, rew, nxt, term)
                ids = torch.nonzero(done).flatten()
                ended = None
                if ids.numel():
                    ended = tensor(res.success)[ids].bool().cpu().numpy()
                    nxt = nxt.clone()
                    nxt[ids] = tensor(core.reset(ids if on_device else ids.cpu().numpy()))
                obs = nxt
                done_steps += n
                if t >= explore and learner.filled >= 2:
                    for _ in range(p.updates_per_step):
                        learner.update()
                bar.update(n, ended)
                if done_steps - last_ckpt >= p.checkpoint_every:
                    state = learner.state(done_steps)
                    save_atomically(ckpt, lambda f, state=state: torch.save(state, f))
                    last_ckpt = done_steps
                if limit is not None and time.monotonic() - started > limit:
                    break
        finally:
            bar.close()
            core.close()
        state = learner.state(done_steps)
        save_atomically(ckpt, lambda f: torch.save(state, f))
        return FastSACPolicy(learner.actor, p.actor_hidden, env_steps=done_steps)
