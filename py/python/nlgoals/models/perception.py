"""Perception encoders: the Lynch et al. / HULC vision network of thesis Fig. 3.2 and the
proprioceptive pass-through."""

from __future__ import annotations

import torch
from torch import nn


class SpatialSoftmax(nn.Module):
    """Per channel, a softmax over the H x W map, then the expected (row, column) coordinate on
    ``linspace(-1, 1)`` grids: (B, C, H, W) -> (B, 2C), ordered (E[row], E[col]) channel by channel.
    The temperature is a fixed buffer (1.0, as in the reference)."""

    def __init__(self, temperature: float = 1.0):
        super().__init__()
        self.register_buffer("temperature", torch.tensor(float(temperature)))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        b, c, h, w = features.shape
        attention = torch.softmax(features.reshape(b, c, h * w) / self.temperature, dim=-1).reshape(b, c, h, w)
        rows = torch.linspace(-1.0, 1.0, h, device=features.device, dtype=features.dtype)
        cols = torch.linspace(-1.0, 1.0, w, device=features.device, dtype=features.dtype)
        expected_row = (attention.sum(dim=3) * rows).sum(dim=-1)
        expected_col = (attention.sum(dim=2) * cols).sum(dim=-1)
        return torch.stack([expected_row, expected_col], dim=-1).reshape(b, 2 * c)


class VisionEncoder(nn.Module):
    """Conv 8/4 -> 32, 4/2 -> 64, 3/1 -> 64 (ReLU, no padding), spatial softmax, FC 512, ReLU,
    FC ``out_dim``, LayerNorm. Input: normalised float frames (N, 3, H, W); at 224 px the spatial
    softmax sees 24 x 24 maps, at 64 px 4 x 4."""

    def __init__(self, out_dim: int = 64, hidden_dim: int = 512):
        super().__init__()
        self.convs = nn.Sequential(
            nn.Conv2d(3, 32, kernel_size=8, stride=4),
            nn.ReLU(),
            nn.Conv2d(32, 64, kernel_size=4, stride=2),
            nn.ReLU(),
            nn.Conv2d(64, 64, kernel_size=3, stride=1),
            nn.ReLU(),
        )
        self.spatial_softmax = SpatialSoftmax()
        self.head = nn.Sequential(
            nn.Linear(128, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, out_dim), nn.LayerNorm(out_dim)
        )
        self.out_dim = out_dim
        self.channels_last = False

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        if frames.dim() != 4 or frames.shape[1] != 3:
            raise ValueError(f"frames must be (N, 3, H, W), got {tuple(frames.shape)}")
        if min(frames.shape[-2:]) < 36:
            raise ValueError(f"frames of {tuple(frames.shape[-2:])} pixels are too small for the conv stack (>= 36)")
        if self.channels_last:
            frames = frames.contiguous(memory_format=torch.channels_last)
        return self.head(self.spatial_softmax(self.convs(frames)))

    def use_channels_last(self, on: bool = True) -> VisionEncoder:
        """Run the convolutions in NHWC (about 2-3x faster on CPUs with oneDNN; same maths)."""
        self.channels_last = on
        self.convs.to(memory_format=torch.channels_last if on else torch.contiguous_format)
        return self


class ProprioEncoder(nn.Module):
    """The selected proprioceptive features, as floats (BabyAI: the direction 0..3, raw)."""

    def __init__(self, indices: int | list[int] = 1):
        super().__init__()
        idx = list(range(indices)) if isinstance(indices, int) else list(indices)
        self.register_buffer("indices", torch.tensor(idx, dtype=torch.long))
        self.out_dim = len(idx)

    def forward(self, proprio: torch.Tensor) -> torch.Tensor:
        return proprio.index_select(-1, self.indices).float()
