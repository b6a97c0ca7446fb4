"""Which world a dataset belongs to, and the backbone features of its trajectories by world.

A dataset's manifest says what generated it; ``world_of`` is the one place that reads this, and
``FEATURES`` maps each world to its extractor (BabyAI: episodes; tabletop: language windows), so
code above the data layer asks for ``cached_features`` and never tests the world itself."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

from nlgoals.backbones import Backbone
from nlgoals.data.babyai import episode_features
from nlgoals.data.calvin import is_calvin_dir
from nlgoals.data.tabletop import window_features
from nlgoals.features import Features
from nlgoals.reproducibility import pinned_threads

#: The worlds datasets come from.
WORLDS = ("babyai", "tabletop")


def world_of(data: str | os.PathLike) -> str:
    """``"tabletop"`` when ``data``'s manifest config names the tabletop world or ``data`` is a CALVIN
    directory (``nlgoals.data.calvin``), else ``"babyai"``."""
    if is_calvin_dir(data):
        return "tabletop"
    manifest = Path(data) / "manifest.json"
    if not manifest.exists():
        return "babyai"
    config = json.loads(manifest.read_text())["config"]
    # Stored format 1 had no ``world``: a top-level tabletop part, null for BabyAI.
    world = config.get("world", {"tabletop": True} if config.get("tabletop") is not None else {})
    return "tabletop" if "tabletop" in world else "babyai"


def _tabletop_features(backbone: Backbone, data, cache_dir, *, frame_size: int = 64, **kw) -> Features:
    # Encoded on the backbone's pinned threads, as the BabyAI encoder pins them itself.
    with pinned_threads(backbone.threads):
        return window_features(backbone, data, cache_dir, frame_size=frame_size, progress=kw.get("progress", True))


#: world -> ``extractor(backbone, data, cache_dir, *, frame_size, **kw) -> Features`` (cached).
FEATURES: dict[str, Callable[..., Features]] = {"babyai": episode_features, "tabletop": _tabletop_features}


def cached_features(
    backbone: Backbone, data: str | os.PathLike, cache_dir: str | os.PathLike, *, frame_size: int = 64, **kw
) -> Features:
    """The backbone features of ``data``'s trajectories (its world's extractor), cached in
    ``cache_dir`` under the dataset's and backbone's digests."""
    return FEATURES[world_of(data)](backbone, data, cache_dir, frame_size=frame_size, **kw)
