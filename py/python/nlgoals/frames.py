"""Frames as the networks see them: uint8 RGB standardised with CLIP's per-channel statistics.

Every model (backbones, CLIPT's inputs, the CBC policies' perception) normalises frames the same
way, so this sits below all of them and imports nothing from ``nlgoals``."""

from __future__ import annotations

import torch

#: Per-channel statistics of CLIP's preprocessing (and of every frame fed to our models).
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)
#: The reference's evaluation-time statistics (spec §3.6's train/eval mismatch; reference-compat only).
HALF_MEAN = HALF_STD = (0.5, 0.5, 0.5)


def normalise(frames: torch.Tensor, mean=CLIP_MEAN, std=CLIP_STD) -> torch.Tensor:
    """uint8 (..., 3, H, W) -> float32 scaled to [0, 1], then standardised per channel."""
    std_t = torch.tensor(std, device=frames.device)
    scale = 1.0 / (255.0 * std_t)
    shift = -torch.tensor(mean, device=frames.device) / std_t
    # Channels last for the arithmetic: frames from the loader and the envs are NHWC in memory,
    # where this is a contiguous pass (about 10x faster than broadcasting over a strided layout).
    nhwc = frames.movedim(-3, -1)
    return torch.addcmul(shift, nhwc.float(), scale).movedim(-1, -3)


def stats_for(name: str) -> tuple[tuple, tuple]:
    """(mean, std) for ``"clip"`` or ``"half"``."""
    if name == "clip":
        return CLIP_MEAN, CLIP_STD
    if name == "half":
        return HALF_MEAN, HALF_STD
    raise ValueError(f"normalisation stats must be 'clip' or 'half', got {name!r}")
