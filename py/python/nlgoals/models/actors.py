"""Action heads: discrete (BabyAI) and the discretised logistic mixture (DLML, CALVIN's 7-D actions).

The DLML follows Salimans et al. / HULC with the reference's deviations fixed (spec §2.7): the
mid-bin fallback uses (num_bins - 1) / 2 (the reference used the action dimension), log-scales are
clamped at ``min_log_scale`` (the reference did not), and samples are clamped to the bounds."""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional


class DiscreteActor(nn.Module):
    """Linear -> 3N -> ReLU -> N logits; cross-entropy over the given steps; argmax to act."""

    def __init__(self, in_dim: int, num_actions: int = 7):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(in_dim, 3 * num_actions), nn.ReLU(), nn.Linear(3 * num_actions, num_actions))
        self.num_actions = num_actions

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return self.net(h)

    def loss(self, out: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Mean cross-entropy over the rows (packed steps)."""
        return functional.cross_entropy(out, actions.long())

    def act(self, out: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The greedy action (``generator`` is unused: nothing is drawn)."""
        return out.argmax(dim=-1)


def dlml_log_prob(
    y: torch.Tensor,
    means: torch.Tensor,
    log_scales: torch.Tensor,
    logits: torch.Tensor,
    *,
    low: float = -1.0,
    high: float = 1.0,
    num_bins: int = 256,
    min_log_scale: float = -7.0,
) -> torch.Tensor:
    """log P(y) per row, summed over action dims. ``y``: (P, D); parameters: (P, D, K)."""
    log_scales = log_scales.clamp(min=min_log_scale)
    centered = y.unsqueeze(-1) - means
    inv = torch.exp(-log_scales)
    half_bin = 0.5 * (high - low) / (num_bins - 1)
    plus_in = inv * (centered + half_bin)
    minus_in = inv * (centered - half_bin)
    mass = torch.sigmoid(plus_in) - torch.sigmoid(minus_in)
    log_cdf_plus = plus_in - functional.softplus(plus_in)  # the lowest bin: all mass below its upper edge
    log_one_minus_cdf_minus = -functional.softplus(minus_in)  # the highest bin: all mass above its lower edge
    mid_in = inv * centered
    log_pdf_mid = mid_in - log_scales - 2.0 * functional.softplus(mid_in)
    fallback = log_pdf_mid - math.log((num_bins - 1) / 2)
    interior = torch.where(mass > 1e-5, torch.log(mass.clamp(min=1e-12)), fallback)
    yk = y.unsqueeze(-1).expand_as(means)
    per_component = torch.where(
        yk < low + 1e-3, log_cdf_plus, torch.where(yk > high - 1e-3, log_one_minus_cdf_minus, interior)
    )
    mixture = torch.logsumexp(per_component + functional.log_softmax(logits, dim=-1), dim=-1)
    return mixture.sum(dim=-1)


class DLMLActor(nn.Module):
    """Three heads (means, log-scales, mixture logits), each (P, D, K): K logistic mixtures per
    action dimension over ``num_bins`` values in [low, high]."""

    def __init__(
        self,
        in_dim: int,
        action_dim: int = 7,
        num_mixtures: int = 10,
        *,
        low: float = -1.0,
        high: float = 1.0,
        num_bins: int = 256,
        min_log_scale: float = -7.0,
    ):
        super().__init__()
        self.action_dim, self.num_mixtures = action_dim, num_mixtures
        self.low, self.high, self.num_bins, self.min_log_scale = low, high, num_bins, min_log_scale
        self.means = nn.Linear(in_dim, action_dim * num_mixtures)
        self.log_scales = nn.Linear(in_dim, action_dim * num_mixtures)
        self.logits = nn.Linear(in_dim, action_dim * num_mixtures)

    def forward(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        shape = (*h.shape[:-1], self.action_dim, self.num_mixtures)
        return self.means(h).reshape(shape), self.log_scales(h).reshape(shape), self.logits(h).reshape(shape)

    def loss(self, out, actions: torch.Tensor) -> torch.Tensor:
        """Mean negative log-likelihood over the rows."""
        means, log_scales, logits = out
        lp = dlml_log_prob(
            actions,
            means,
            log_scales,
            logits,
            low=self.low,
            high=self.high,
            num_bins=self.num_bins,
            min_log_scale=self.min_log_scale,
        )
        return -lp.mean()

    def act(self, out, generator: torch.Generator | None = None) -> torch.Tensor:
        """A sample: Gumbel-max over each dimension's mixture, then an inverse-CDF logistic draw,
        clamped to [low, high]."""
        means, log_scales, logits = out
        u = torch.rand(logits.shape, generator=generator, device=logits.device).clamp(1e-5, 1 - 1e-5)
        component = (logits - torch.log(-torch.log(u))).argmax(dim=-1, keepdim=True)
        mu = means.gather(-1, component).squeeze(-1)
        s = log_scales.clamp(min=self.min_log_scale).gather(-1, component).squeeze(-1)
        u2 = torch.rand(mu.shape, generator=generator, device=mu.device).clamp(1e-5, 1 - 1e-5)
        return (mu + torch.exp(s) * (torch.log(u2) - torch.log1p(-u2))).clamp(self.low, self.high)
