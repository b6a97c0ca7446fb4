"""CLIPT (thesis §3.4, spec §1.2-1.4): trajectory embeddings from frozen backbone features.

A trajectory is its first and last frame. The visual head embeds ``[v_start ; v_end]``; the textual
head (phase 2, "contextualised") embeds the instruction with the start frame, in the thesis' order
``[v_start ; v_text]`` (the reference code used ``[v_text ; v_start]``: ``text_first=True``). In
phase 1 the textual embedding is the backbone's text feature itself. Heads output un-normalised
embeddings (what GCBC consumes); the loss normalises them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional

#: CLIP's initial inverse temperature, as a logit: ln(1 / 0.07).
INIT_LOGIT_SCALE = math.log(1 / 0.07)
#: CLIP's cap on the inverse temperature (100), as a logit.
MAX_LOGIT_SCALE = math.log(100.0)


@dataclass
class CLIPTConfig:
    """CLIPT's shape and the choices the reference made differently."""

    #: Backbone embedding width u (768 for ViT-L/14).
    emb_dim: int = 768
    #: Phase 2: a textual head over [start frame ; text] (False: phase 1, the raw text feature).
    contextualize_text: bool = False
    #: CLIP's exponentiated temperature; False reproduces the reference (the raw parameter,
    #: clamped to [0, ln 100], multiplies the logits).
    exp_temperature: bool = True
    #: The reference's input order for the textual head, [text ; start frame].
    text_first: bool = False


#: Input parts the masking ablation (thesis Table 4.3) can zero: the visual head's end frame, the
#: textual head's text, or its start-frame context. "second_half" zeroes the second half of both
#: heads' inputs in the thesis order (v_end and v_text), the thesis' "masked" row.
MASKS = ("none", "vis_end", "txt_text", "txt_context", "second_half")


def mlp(emb_dim: int) -> nn.Sequential:
    """Linear(2u -> u) -> ReLU -> Linear(u -> u)."""
    return nn.Sequential(nn.Linear(2 * emb_dim, emb_dim), nn.ReLU(), nn.Linear(emb_dim, emb_dim))


def contrastive_loss(visual: torch.Tensor, textual: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """Symmetric InfoNCE over a batch of matching pairs (row i of each is pair i)."""
    v, t = functional.normalize(visual, dim=-1), functional.normalize(textual, dim=-1)
    logits = scale * v @ t.T
    labels = torch.arange(len(v), device=v.device)
    return 0.5 * (functional.cross_entropy(logits, labels) + functional.cross_entropy(logits.T, labels))


class CLIPT(nn.Module):
    """The two trajectory heads and the temperature; the backbone stays outside (frozen)."""

    def __init__(self, config: CLIPTConfig):
        super().__init__()
        self.config = config
        self.visual_head = mlp(config.emb_dim)
        self.textual_head = mlp(config.emb_dim) if config.contextualize_text else None
        self.temperature = nn.Parameter(torch.tensor(INIT_LOGIT_SCALE))
        #: The masking ablation in force (evaluation only; see ``MASKS``).
        self.mask = "none"

    def set_mask(self, mask: str) -> None:
        """Zero part of the heads' inputs from now on (``MASKS``)."""
        if mask not in MASKS:
            raise ValueError(f"mask must be one of {MASKS}, got {mask!r}")
        self.mask = mask

    def visual(self, start: torch.Tensor, end: torch.Tensor) -> torch.Tensor:
        """Visual trajectory embedding from the start and end frames' features (B, u)."""
        if self.mask in ("vis_end", "second_half"):
            end = torch.zeros_like(end)
        return self.visual_head(torch.cat([start, end], dim=-1).float())

    def textual(self, text: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
        """Textual trajectory embedding: the text feature (phase 1) or the head over it and the
        start frame (phase 2)."""
        if self.mask in ("txt_text", "second_half"):
            text = torch.zeros_like(text)
        if self.textual_head is None:
            return text.float()
        if self.mask == "txt_context":
            start = torch.zeros_like(start)
        pair = [text, start] if self.config.text_first else [start, text]
        return self.textual_head(torch.cat(pair, dim=-1).float())

    def scale(self) -> torch.Tensor:
        """The inverse temperature multiplying the logits."""
        t = self.temperature
        return t.clamp(max=MAX_LOGIT_SCALE).exp() if self.config.exp_temperature else t

    def loss(self, start: torch.Tensor, end: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        """The symmetric contrastive loss of a batch of (trajectory, instruction) pairs."""
        return contrastive_loss(self.visual(start, end), self.textual(text, start), self.scale())

    @torch.no_grad()
    def after_step(self) -> None:
        """Keep the temperature in range after an optimiser step (the reference clamps to [0, ln 100])."""
        low = -math.inf if self.config.exp_temperature else 0.0
        self.temperature.clamp_(low, MAX_LOGIT_SCALE)

    def freeze_visual(self) -> None:
        """Phase 2: the visual head is fixed; the textual head and the temperature learn."""
        for p in self.visual_head.parameters():
            p.requires_grad_(False)
