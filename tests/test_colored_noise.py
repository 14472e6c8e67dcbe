"""Colored exploration noise: its spectrum, and that it reaches the environment's actions only."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from getup_bench.agents.colored_noise import ColoredNoiseProcess, ColoredSquashedGaussian, powerlaw_noise


def _lag1(x: np.ndarray) -> float:
    return float(np.mean(x[..., 1:] * x[..., :-1]))


def test_powerlaw_noise_is_unit_variance_and_correlated_by_beta():
    rng = np.random.default_rng(0)
    white, pink, red = (powerlaw_noise(b, (200, 3, 101), rng) for b in (0.0, 1.0, 2.0))
    for x in (white, pink, red):
        np.testing.assert_allclose(x.std(axis=-1), 1.0, atol=1e-9)
        np.testing.assert_allclose(x.mean(axis=-1), 0.0, atol=1e-9)
    assert abs(_lag1(white)) < 0.05
    assert 0.3 < _lag1(pink) < _lag1(red) < 1.0


def test_process_draws_one_step_per_call_and_redraws_when_used_up():
    p = ColoredNoiseProcess(1.0, n=4, dims=5, length=10, seed=3)
    seq = np.stack([p.sample() for _ in range(25)], axis=-1)
    assert seq.shape == (4, 5, 25)
    np.testing.assert_allclose(seq[..., :10].std(axis=-1), 1.0, atol=1e-9)  # one whole sequence
    assert not np.allclose(seq[..., 10:20], seq[..., :10])
    with pytest.raises(ValueError, match="at least 2 steps"):
        ColoredNoiseProcess(1.0, 1, 1, 1)


def test_distribution_colors_rollout_rows_only():
    dist = ColoredSquashedGaussian(5, ColoredNoiseProcess(1.0, n=4, dims=5, length=8, seed=0))
    mean, log_std = torch.zeros(4, 5), torch.zeros(4, 5)
    torch.manual_seed(0)
    white = dist.actions_from_params(mean, log_std)
    dist.rollout = True
    expected = np.tanh(ColoredNoiseProcess(1.0, n=4, dims=5, length=8, seed=0).sample())
    np.testing.assert_allclose(dist.actions_from_params(mean, log_std).numpy(), expected, rtol=1e-6)
    batch = torch.zeros(32, 5, requires_grad=True)  # a training batch: white and differentiable
    actions, _ = dist.log_prob_from_params(batch, torch.zeros(32, 5))
    assert actions.requires_grad and actions.shape == (32, 5)
    assert not torch.allclose(white, torch.tanh(torch.as_tensor(expected, dtype=white.dtype)))
