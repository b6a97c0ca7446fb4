"""OpenCLIP backbones via ``open_clip_torch`` (the thesis: ``ViT-L-14`` / ``laion2b_s32b_b82k``).

Weights come from a local file (``pretrained="/path/to/open_clip_pytorch_model.bin"``) or, for a
tag such as ``laion2b_s32b_b82k``, from the local Hugging Face cache with the hub forced offline:
nothing is downloaded at run time. ``pretrained=None`` builds random weights from a seed, which the
tests use with a tiny architecture given as an OpenCLIP model-config file.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import torch
from torch.nn import functional

from nlgoals.backbones import Backbone
from nlgoals.frames import normalise, stats_for


@contextmanager
def _offline():
    """Force the Hugging Face hub offline for the duration (restoring the previous setting)."""
    keys = ("HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE")
    old = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in keys})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class OpenCLIPBackbone(Backbone):
    """An OpenCLIP model's ``encode_image`` / ``encode_text`` (un-normalised features)."""

    def __init__(self, model_name: str, pretrained: str | None, *, model_config: dict | None = None, seed: int = 0):
        super().__init__()
        import open_clip

        if model_config is not None:
            # A custom architecture: OpenCLIP registers configs from files named after the model.
            with tempfile.TemporaryDirectory() as d:
                path = Path(d) / f"{model_name}.json"
                path.write_text(json.dumps(model_config))
                open_clip.add_model_config(path)
        if model_name not in open_clip.list_models():
            raise ValueError(f"unknown OpenCLIP model {model_name!r} (see open_clip.list_models())")
        self.model_name, self.pretrained, self.model_config, self.seed = model_name, pretrained, model_config, seed
        if pretrained is None:
            torch.manual_seed(seed)
        elif not Path(pretrained).is_file() and pretrained not in open_clip.list_pretrained_tags_by_model(model_name):
            raise ValueError(
                f"OpenCLIP pretrained {pretrained!r}: neither a local file nor a known tag of {model_name}"
            )
        try:
            with _offline():
                model, _, _ = open_clip.create_model_and_transforms(model_name, pretrained=pretrained)
        except Exception as e:  # the hub's offline error, a corrupt file, ...
            raise RuntimeError(
                f"could not load OpenCLIP {model_name} weights {pretrained!r} offline ({type(e).__name__}: {e}). "
                "Pass a local checkpoint file, or put the weights in the Hugging Face cache beforehand."
            ) from None
        self.model = model.eval()
        self.tokenizer = open_clip.get_tokenizer(model_name)
        size = model.visual.image_size
        self.image_size = size[0] if isinstance(size, tuple | list) else int(size)
        with torch.no_grad():
            self.emb_dim = int(model.encode_text(self.tokenizer(["a"])).shape[-1])

    def encode_images(self, frames: torch.Tensor, *, stats: str = "clip") -> torch.Tensor:
        # OpenCLIP's preprocessing (bicubic resize of the short side, centre crop, CLIP statistics)
        # on tensors; the frames are square, so the crop is the identity.
        x = frames.float() / 255.0
        s = self.image_size
        if x.shape[-2:] != (s, s):
            x = functional.interpolate(x, size=(s, s), mode="bicubic", antialias=True, align_corners=False)
        x = normalise((x.clamp(0, 1) * 255.0), *stats_for(stats))
        return self.model.encode_image(x).float()

    def encode_text(self, texts: list[str]) -> torch.Tensor:
        return self.model.encode_text(self.tokenizer(list(texts))).float()

    @staticmethod
    def reference_for(model_name: str, pretrained: str | None, model_config: dict | None = None, seed: int = 0) -> dict:
        """The reference of an OpenCLIP backbone, without building it."""
        return {
            "kind": "openclip",
            "model": model_name,
            "pretrained": pretrained,
            "model_config": model_config,
            "seed": seed,
        }

    def reference(self) -> dict:
        return self.reference_for(self.model_name, self.pretrained, self.model_config, self.seed)

    @classmethod
    def from_reference(cls, ref: dict) -> OpenCLIPBackbone:
        """Rebuild from ``reference()``'s dict."""
        return cls(ref["model"], ref.get("pretrained"), model_config=ref.get("model_config"), seed=ref.get("seed", 0))
