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
