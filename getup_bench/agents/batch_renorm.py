"""CrossQ with a faster batch variance in sb3-contrib's BatchRenorm.

torch's CPU ``Tensor.var(dim=0)`` (a Welford reduction down the columns) is several times slower
than a two-pass mean of squares on CrossQ's batches, and BatchRenorm runs it in every layer of the
actor and both critics at every update (``benchmarks/batch_renorm.py`` measures the update rate
with either layer). :class:`TwoPassBatchRenorm1d` is sb3-contrib's layer
with only that line changed; its outputs, gradients and running statistics agree with the
original to float32 rounding, not bit for bit. :class:`TwoPassCrossQ` puts it in place of every
``BatchRenorm1d`` when a model is built or loaded; the saved parameters are the same either way.
"""

from __future__ import annotations

import torch
from sb3_contrib import CrossQ
from sb3_contrib.common.torch_layers import BatchRenorm1d


def batch_variance(x: torch.Tensor) -> torch.Tensor:
    """The unbiased variance over the batch (dim 0), as ``x.var(dim=0)``, in two passes."""
    centred = x - x.mean(dim=0, keepdim=True)
    return (centred * centred).sum(dim=0) / (x.shape[0] - 1)


class TwoPassBatchRenorm1d(BatchRenorm1d):
    """sb3-contrib's ``BatchRenorm1d`` (sb3_contrib/common/torch_layers.py) with the batch
    variance of :func:`batch_variance`; everything else is that layer's forward as it is."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training:
            batch_mean = x.mean(dim=0)
            batch_var = batch_variance(x)
            batch_std = (batch_var + self.eps).sqrt()
            if self.steps > self.warmup_steps:
                running_std = (self.ra_var + self.eps).sqrt()
                r = (batch_std / running_std).detach().clamp(1 / self.rmax, self.rmax)
                d = ((batch_mean - self.ra_mean) / running_std).detach().clamp(-self.dmax, self.dmax)
                custom_mean = batch_mean - d * batch_var.sqrt() / r
                custom_var = batch_var / (r**2)
            else:
                custom_mean, custom_var = batch_mean, batch_var
            self.ra_mean += self.momentum * (batch_mean.detach() - self.ra_mean)
            self.ra_var += self.momentum * (batch_var.detach() - self.ra_var)
            self.steps += 1
        else:
            custom_mean, custom_var = self.ra_mean, self.ra_var
        x = (x - custom_mean[None]) / (custom_var[None] + self.eps).sqrt()
        if self.affine:
            x = self.scale * x + self.bias
        return x


def use_two_pass_batch_renorm(module: torch.nn.Module) -> int:
    """Turn every ``BatchRenorm1d`` in ``module`` into a :class:`TwoPassBatchRenorm1d` in place
    (same parameters and buffers); returns how many."""
    layers = [m for m in module.modules() if type(m) is BatchRenorm1d]
    for layer in layers:
        layer.__class__ = TwoPassBatchRenorm1d
    return len(layers)


class TwoPassCrossQ(CrossQ):
    """sb3-contrib's CrossQ with :class:`TwoPassBatchRenorm1d` layers (built, or loaded: SB3's
    ``load`` sets a model up through ``_setup_model`` too)."""

    def _setup_model(self) -> None:
        super()._setup_model()
        use_two_pass_batch_renorm(self.policy)
