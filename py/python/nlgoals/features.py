"""Backbone features of a dataset's episodes, computed once and cached.

CLIPT and GCBC see a trajectory through its first and last frame and its instruction, all through
a frozen backbone, so each episode needs three backbone vectors. They are computed in one pass over
the dataset (texts repeat, so each distinct string is encoded once) and saved as ``.npz``, keyed by
the backbone's digest so a stale cache is never used."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

import nlgoals_rs
from nlgoals.backbones import Backbone
from nlgoals.reproducibility import pinned_threads

#: ``info()["split"]`` codes.
SPLITS = {"train": 0, "val": 1}


def backbone_digest(backbone: Backbone) -> str:
    """A short stable digest of a backbone's reference (weights included for the embedded kind)."""
    ref = backbone.reference()
    key = {k: (v if not isinstance(v, bytes) else hashlib.sha256(v).hexdigest()) for k, v in ref.items()}
    return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:16]


class Features:
    """Per-episode backbone features, indexed by global episode id."""

    def __init__(self, arrays: dict):
        self.start: np.ndarray = arrays["start"]
        self.end: np.ndarray = arrays["end"]
        self.text: np.ndarray = arrays["text"]
        self.task: np.ndarray = arrays["task"]
        self.split: np.ndarray = arrays["split"]
        self.frame_size = int(arrays["frame_size"])
        self.digest = str(arrays["digest"])

    def __len__(self) -> int:
        return len(self.task)

    def ids(self, split: str) -> np.ndarray:
        """Global ids of the episodes in ``split``."""
        if split not in SPLITS:
            raise ValueError(f"split must be one of {sorted(SPLITS)}, got {split!r}")
        return np.flatnonzero(self.split == SPLITS[split])

    def torch(self, name: str, ids) -> torch.Tensor:
        """Rows ``ids`` of ``start``/``end``/``text`` as a float tensor."""
        return torch.from_numpy(getattr(self, name)[np.asarray(ids)]).float()


@torch.no_grad()
def encode_dataset(
    backbone: Backbone,
    data: str | os.PathLike,
    *,
    frame_size: int = 64,
    text: str = "mission",
    batch_size: int = 512,
    progress: bool = True,
) -> Features:
    """Backbone features of every episode's first frame, last frame and instruction, computed on
    ``backbone.threads`` threads."""
    with pinned_threads(backbone.threads):
        return _encode(backbone, data, frame_size, text, batch_size, progress)


def _encode(backbone: Backbone, data, frame_size: int, text: str, batch_size: int, progress: bool) -> Features:
    ds = nlgoals_rs.Dataset(data)
    info = ds.info()
    n, u = len(ds), backbone.emb_dim
    start, end, txt = (np.empty((n, u), np.float32) for _ in range(3))
    cache: dict[str, np.ndarray] = {}
    for lo in tqdm(range(0, n, batch_size), desc="backbone features", disable=not progress, leave=False):
        idx = np.arange(lo, min(lo + batch_size, n), dtype=np.int64)
        b = ds.batch(idx, frame_size=frame_size, frames="first_last", text=text)
        frames = torch.from_numpy(b["frames"]).permute(0, 1, 4, 2, 3)  # (B, 2, 3, H, W)
        feats = backbone.encode_images(frames.reshape(-1, *frames.shape[2:])).reshape(len(idx), 2, u)
        start[idx], end[idx] = feats[:, 0].numpy(), feats[:, 1].numpy()
        new = sorted({t for t in b["text"] if t not in cache})
        if new:
            for t, f in zip(new, backbone.encode_text(new).numpy(), strict=True):
                cache[t] = f
        txt[idx] = np.stack([cache[t] for t in b["text"]])
    return Features(
        {
            "start": start,
            "end": end,
            "text": txt,
            "task": info["task"],
            "split": info["split"],
            "frame_size": frame_size,
            "digest": backbone_digest(backbone),
        }
    )


def is_tabletop(data: str | os.PathLike) -> bool:
    """Whether ``data`` is a tabletop dataset (its manifest's config has a ``tabletop`` world)."""
    manifest = Path(data) / "manifest.json"
    if not manifest.exists():
        return False
    config = json.loads(manifest.read_text())["config"]
    # Format 1 had no ``world``: a tabletop part at the top level, absent for BabyAI.
    return "tabletop" in config.get("world", config)


def cached(path: str | os.PathLike, compute) -> Features:
    """The ``Features`` saved at ``path``, or ``compute()``'s, saved there first (atomically)."""
    path = Path(path)
    if path.exists():
        with np.load(path) as z:
            return Features(dict(z))
    feats = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")  # unique per process (DDP ranks may race)
    np.savez(
        tmp,
        **{k: getattr(feats, k) for k in ("start", "end", "text", "task", "split")},
        frame_size=feats.frame_size,
        digest=feats.digest,
    )
    tmp.replace(path)
    return feats


def cached_features(
    backbone: Backbone, data: str | os.PathLike, cache_dir: str | os.PathLike, *, frame_size: int = 64, **kw
) -> Features:
    """``encode_dataset``, cached in ``cache_dir`` under the dataset's and backbone's digests. A
    tabletop language dataset gives its windows' first/last frames and instructions instead (both
    on ``backbone.threads`` threads)."""
    if is_tabletop(data):
        from nlgoals.data.tabletop import window_features

        with pinned_threads(backbone.threads):
            return window_features(backbone, data, cache_dir, frame_size=frame_size, progress=kw.get("progress", True))
    manifest = Path(data) / "manifest.json"
    data_key = hashlib.sha256(manifest.read_bytes()).hexdigest()[:12] if manifest.exists() else "nomanifest"
    text = kw.get("text", "mission")
    path = Path(cache_dir) / f"features-{data_key}-{backbone_digest(backbone)}-{frame_size}-{text}.npz"
    return cached(path, lambda: encode_dataset(backbone, data, frame_size=frame_size, **kw))
