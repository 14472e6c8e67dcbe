"""Temporally correlated ("colored") exploration noise for the SB3 off-policy agents.

Eberhard et al., "Pink Noise Is All You Need: Colored Noise Exploration in Deep Reinforcement
Learning" (ICLR 2023): replacing the white Gaussian sample of SAC-style policies by noise with
power spectral density ``1/f**beta`` (beta 1: pink) explores further in the same number of steps.
Only the actions sent to the environment change; the actor's loss keeps its reparameterised white
sample. ``beta=0`` is white noise, ``beta=2`` red (Brownian-like).
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution


def powerlaw_noise(beta: float, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    """Gaussian sequences along the last axis with power spectral density ``∝ 1/f**beta``,
    each scaled to zero mean and unit variance (the marginal of white ``N(0, 1)`` noise)."""
    steps = shape[-1]
    freqs = np.fft.rfftfreq(steps)
    freqs[0] = freqs[1] if steps > 1 else 1.0  # no infinite DC power
    amplitude = freqs ** (-beta / 2.0)
    spectrum = rng.standard_normal(shape[:-1] + freqs.shape) + 1j * rng.standard_normal(
        shape[:-1] + freqs.shape
    )
    series = np.fft.irfft(spectrum * amplitude, n=steps, axis=-1)
    series -= series.mean(axis=-1, keepdims=True)
    return series / np.maximum(series.std(axis=-1, keepdims=True), 1e-12)


class ColoredNoiseProcess:
    """``n`` independent streams of ``dims``-dimensional colored noise, drawn one step at a time.

    Each stream is a sequence of ``length`` steps, redrawn when used up (upstream's and the
    paper's choice: the sequence length is the episode length)."""

    def __init__(self, beta: float, n: int, dims: int, length: int, seed: int | None = None):
        if length < 2:
            raise ValueError(f"colored noise needs sequences of at least 2 steps, got {length}")
        self.beta, self.n, self.dims, self.length = beta, n, dims, length
        self.rng = np.random.default_rng(seed)
        self._buffer = np.empty((n, dims, 0))
        self._t = 0

    def sample(self) -> np.ndarray:
        """The next ``(n, dims)`` sample."""
        if self._t >= self._buffer.shape[-1]:
            self._buffer = powerlaw_noise(self.beta, (self.n, self.dims, self.length), self.rng)
            self._t = 0
        out = self._buffer[..., self._t]
        self._t += 1
        return out


class ColoredSquashedGaussian(SquashedDiagGaussianDistribution):
    """SB3's tanh-squashed Gaussian whose rollout samples are ``mean + std * colored noise``.

    Only while ``rollout`` is set (by :class:`ColoredNoiseCallback`) and the batch is one row per
    environment; every other sample (the actor and critic losses) stays white and differentiable."""

    def __init__(self, action_dim: int, process: ColoredNoiseProcess):
        super().__init__(action_dim)
        self.process = process
        self.rollout = False

    def sample(self) -> torch.Tensor:
        mean = self.distribution.mean
        if not self.rollout or tuple(mean.shape) != (self.process.n, self.process.dims):
            return super().sample()
        eps = torch.as_tensor(self.process.sample(), dtype=mean.dtype, device=mean.device)
        self.gaussian_actions = mean + self.distribution.stddev * eps
        return torch.tanh(self.gaussian_actions)


class ColoredNoiseCallback(BaseCallback):
    """Installs :class:`ColoredSquashedGaussian` on the model's actor at the start of training and
    switches it to colored samples for the duration of each rollout."""

    def __init__(self, beta: float, episode_steps: int, seed: int | None = None):
        super().__init__()
        self.beta, self.episode_steps, self.seed = beta, episode_steps, seed
        self.dist: ColoredSquashedGaussian | None = None

    def _on_training_start(self) -> None:
        actor = self.model.actor
        if not isinstance(actor.action_dist, SquashedDiagGaussianDistribution):
            raise ValueError("colored exploration noise needs a squashed Gaussian actor (use_sde=False)")
        dims = actor.action_dist.action_dim
        process = ColoredNoiseProcess(self.beta, self.model.n_envs, dims, self.episode_steps, self.seed)
        self.dist = ColoredSquashedGaussian(dims, process)
        actor.action_dist = self.dist

    def _on_rollout_start(self) -> None:
        self.dist.rollout = True

    def _on_rollout_end(self) -> None:
        self.dist.rollout = False

    def _on_step(self) -> bool:
        return True
