"""Perception encoders: the Lynch et al. / HULC vision network of thesis Fig. 3.2, a tile-aligned
variant for gridworld frames, FiLM conditioning of either, and the proprioceptive pass-through."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional

from nlgoals.frames import CLIP_MEAN, CLIP_STD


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


class FiLMBlock(nn.Module):
    """A residual 3x3 convolution whose channels the specification scales and shifts (FiLM, Perez
    et al. 2018, as in BabyAI's baselines): ``x + ReLU((1 + gamma(s)) * conv(x) + beta(s))``.

    Concatenating the goal to the GRU's input (the thesis) can only add to what perception already
    extracts; FiLM lets the goal choose *which* objects the feature maps keep, so localising the
    goal's object pays off from the first step. gamma and beta start at zero (a plain residual
    block), and with ``spec_dim = 0`` the block is unconditioned."""

    def __init__(self, channels: int, spec_dim: int):
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, kernel_size=3, padding=1)
        self.film = nn.Linear(spec_dim, 2 * channels) if spec_dim > 0 else None
        if self.film is not None:
            nn.init.zeros_(self.film.weight)
            nn.init.zeros_(self.film.bias)

    def forward(self, x: torch.Tensor, spec: torch.Tensor | None) -> torch.Tensor:
        h = self.conv(x)
        if self.film is not None:
            if spec is None:
                raise ValueError("a FiLM block needs the specification")
            gamma, beta = self.film(spec.to(h.dtype)).chunk(2, dim=-1)
            h = h * (1 + gamma[:, :, None, None]) + beta[:, :, None, None]
        return x + functional.relu(h)


class VisionEncoder(nn.Module):
    """Conv 8/4 -> 32, 4/2 -> 64, 3/1 -> 64 (ReLU, no padding), spatial softmax, FC 512, ReLU,
    FC ``out_dim``, LayerNorm. Input: normalised float frames (N, 3, H, W); at 224 px the spatial
    softmax sees 24 x 24 maps, at 64 px 4 x 4. ``film_blocks`` > 0 inserts that many ``FiLMBlock``s
    (conditioned on a ``spec_dim``-wide specification) before the spatial softmax; 0 is the thesis'
    network."""

    def __init__(self, out_dim: int = 64, hidden_dim: int = 512, *, spec_dim: int = 0, film_blocks: int = 0):
        super().__init__()
        self.convs = nn.Sequential(
            nn.Conv2d(3, 32, kernel_size=8, stride=4),
            nn.ReLU(),
            nn.Conv2d(32, 64, kernel_size=4, stride=2),
            nn.ReLU(),
            nn.Conv2d(64, 64, kernel_size=3, stride=1),
            nn.ReLU(),
        )
        self.blocks = nn.ModuleList(FiLMBlock(64, spec_dim) for _ in range(film_blocks))
        self.spatial_softmax = SpatialSoftmax()
        self.head = nn.Sequential(
            nn.Linear(128, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, out_dim), nn.LayerNorm(out_dim)
        )
        self.out_dim = out_dim
        self.channels_last = False

    def feature_map(self, frames: torch.Tensor, spec: torch.Tensor | None = None) -> torch.Tensor:
        """The (N, 64, h, w) map the spatial softmax reads (after any FiLM blocks)."""
        if frames.dim() != 4 or frames.shape[1] != 3:
            raise ValueError(f"frames must be (N, 3, H, W), got {tuple(frames.shape)}")
        if min(frames.shape[-2:]) < 36:
            raise ValueError(f"frames of {tuple(frames.shape[-2:])} pixels are too small for the conv stack (>= 36)")
        if self.channels_last:
            frames = frames.contiguous(memory_format=torch.channels_last)
        x = self.convs(frames)
        for block in self.blocks:
            x = block(x, spec)
        return x

    def forward(self, frames: torch.Tensor, spec: torch.Tensor | None = None) -> torch.Tensor:
        return self.head(self.spatial_softmax(self.feature_map(frames, spec)))

    def use_channels_last(self, on: bool = True) -> VisionEncoder:
        """Run the convolutions in NHWC (about 2-3x faster on CPUs with oneDNN; same maths)."""
        self.channels_last = on
        self.convs.to(memory_format=torch.channels_last if on else torch.contiguous_format)
        return self


class TileEncoder(nn.Module):
    """A vision network aligned with the gridworld's tiles: one ``tile`` x ``tile`` convolution of
    stride ``tile`` gives one ``channels``-wide vector per grid cell (at 8 px per tile, an 8 x 8
    map for an 8 x 8 grid), then ``blocks`` residual 3x3 ``FiLMBlock``s relate neighbouring cells
    (conditioned on the specification when ``spec_dim`` > 0), spatial softmax, FC ``hidden_dim``,
    ReLU, FC ``out_dim``, LayerNorm: the thesis network's read-out on a map whose cells are the
    world's cells. Input: normalised float frames (N, 3, H, W), H and W multiples of ``tile``, or
    uint8 frames, normalised with CLIP's statistics inside the first convolution (it is linear, so
    the per-channel scale and shift fold into its weights and bias: no normalised copy of the
    frames is made, the largest single cost of a training step on a CPU).

    A CPU-scale deviation from thesis Fig 3.2 (the ``small`` preset): its 8/4 first convolution
    straddles tiles, and at 96 px and this budget the thesis network never learned where the
    objects are (``docs/results.md``)."""

    def __init__(
        self,
        tile: int,
        out_dim: int = 64,
        hidden_dim: int = 256,
        *,
        channels: int = 32,
        blocks: int = 2,
        spec_dim: int = 0,
    ):
        super().__init__()
        if tile < 1:
            raise ValueError(f"tile must be >= 1 pixel, got {tile}")
        self.tile = tile
        self.embed = nn.Conv2d(3, channels, kernel_size=tile, stride=tile)
        self.blocks = nn.ModuleList(FiLMBlock(channels, spec_dim) for _ in range(blocks))
        self.spatial_softmax = SpatialSoftmax()
        self.head = nn.Sequential(
            nn.Linear(2 * channels, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, out_dim), nn.LayerNorm(out_dim)
        )
        self.out_dim = out_dim

    def feature_map(self, frames: torch.Tensor, spec: torch.Tensor | None = None) -> torch.Tensor:
        """The (N, channels, H / tile, W / tile) per-cell map the spatial softmax reads."""
        if frames.dim() != 4 or frames.shape[1] != 3:
            raise ValueError(f"frames must be (N, 3, H, W), got {tuple(frames.shape)}")
        h, w = frames.shape[-2:]
        if h % self.tile or w % self.tile:
            raise ValueError(f"frames of {h}x{w} pixels are not whole {self.tile}-pixel tiles")
        if frames.dtype == torch.uint8:
            weight, bias = self._folded_embed()
            x = functional.relu(functional.conv2d(frames.float(), weight, bias, stride=self.tile))
        else:
            x = functional.relu(self.embed(frames))
        for block in self.blocks:
            x = block(x, spec)
        return x

    def forward(self, frames: torch.Tensor, spec: torch.Tensor | None = None) -> torch.Tensor:
        return self.head(self.spatial_softmax(self.feature_map(frames, spec)))

    #: The encoder normalises uint8 frames itself (``feature_map``).
    reads_uint8 = True

    def _folded_embed(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The first convolution's weight and bias on raw 0..255 pixels: conv((x / 255 - mean) / std)
        = conv'(x) with weight w / (255 std) and bias b - sum(w mean / std)."""
        w = self.embed.weight
        std = torch.tensor(CLIP_STD, dtype=w.dtype, device=w.device).view(1, 3, 1, 1)
        mean = torch.tensor(CLIP_MEAN, dtype=w.dtype, device=w.device).view(1, 3, 1, 1)
        return w / (255.0 * std), self.embed.bias - (w * (mean / std)).sum(dim=(1, 2, 3))


class ProprioEncoder(nn.Module):
    """The selected proprioceptive features, as floats (BabyAI: the direction 0..3, raw)."""

    def __init__(self, indices: int | list[int] = 1):
        super().__init__()
        idx = list(range(indices)) if isinstance(indices, int) else list(indices)
        self.register_buffer("indices", torch.tensor(idx, dtype=torch.long))
        self.out_dim = len(idx)

    def forward(self, proprio: torch.Tensor) -> torch.Tensor:
        return proprio.index_select(-1, self.indices).float()
