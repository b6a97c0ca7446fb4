"""Frozen image+text backbones for CLIPT and GCBC (thesis §3.4.1: CLIP ViT-L/14).

Two kinds, one interface (``Backbone``):

- ``embedded``: a small dual encoder this project pre-trains contrastively on its own BabyAI play
  data (``nlgoals pretrain-backbone``). It runs on a CPU, ships nothing and downloads nothing; it
  **stands in** for the foundation model and knows only BabyAI's scenes and words.
- ``openclip``: a real OpenCLIP model via ``open_clip_torch`` (the thesis' ``ViT-L-14`` /
  ``laion2b_s32b_b82k``), from a local checkpoint file or the local cache, never the network.

A backbone is named by a *reference* (a JSON-able dict) that checkpoints store, so loading a
trained CLIPT or GCBC rebuilds its backbone offline: ``load_backbone(ref)``.
"""

from __future__ import annotations

import torch
from torch import nn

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


class Backbone(nn.Module):
    """A frozen dual encoder: images and texts into one ``emb_dim``-wide space (un-normalised)."""

    emb_dim: int
    #: Intra-op threads its feature extraction is pinned to, so the features' bits do not depend
    #: on the caller's thread count (None: the caller's count, results may then depend on it).
    threads: int | None = None

    def encode_images(self, frames: torch.Tensor, *, stats: str = "clip") -> torch.Tensor:
        """uint8 frames (N, 3, H, W) -> (N, emb_dim) features. ``stats="half"`` reproduces the
        reference's evaluation normalisation (0.5/0.5)."""
        raise NotImplementedError

    def encode_text(self, texts: list[str]) -> torch.Tensor:
        """Instructions -> (N, emb_dim) features."""
        raise NotImplementedError

    def reference(self) -> dict:
        """What ``load_backbone`` needs to rebuild this backbone offline."""
        raise NotImplementedError


def stats_for(name: str) -> tuple[tuple, tuple]:
    """(mean, std) for ``"clip"`` or ``"half"``."""
    if name == "clip":
        return CLIP_MEAN, CLIP_STD
    if name == "half":
        return HALF_MEAN, HALF_STD
    raise ValueError(f"normalisation stats must be 'clip' or 'half', got {name!r}")


def load_backbone(ref: dict) -> Backbone:
    """Rebuild a backbone from its reference (see ``Backbone.reference``); frozen, in eval mode."""
    kind = ref.get("kind")
    if kind == "embedded":
        from nlgoals.backbones.embedded import EmbeddedBackbone

        model: Backbone = EmbeddedBackbone.from_reference(ref)
    elif kind == "openclip":
        from nlgoals.backbones.openclip import OpenCLIPBackbone

        model = OpenCLIPBackbone.from_reference(ref)
    else:
        raise ValueError(f"backbone reference kind must be 'embedded' or 'openclip', got {kind!r}")
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model


def load_backbone_file(path) -> Backbone:
    """A backbone from a file written by ``nlgoals pretrain-backbone`` (or any saved reference)."""
    from nlgoals.checkpoint import read_checkpoint

    return load_backbone(read_checkpoint(path, "backbone file", "kind"))


def backbone_from_arg(spec: str) -> Backbone:
    """A backbone named on the command line: a file from ``nlgoals pretrain-backbone``, or
    ``openclip:MODEL:PRETRAINED`` (PRETRAINED a local file or a tag already in the local cache)."""
    if spec.startswith("openclip:"):
        parts = spec.split(":", 2)
        if len(parts) != 3:
            raise ValueError(f"--backbone {spec!r}: expected openclip:MODEL:PRETRAINED")
        from nlgoals.backbones.openclip import OpenCLIPBackbone

        return load_backbone(OpenCLIPBackbone.reference_for(parts[1], parts[2]))
    return load_backbone_file(spec)
