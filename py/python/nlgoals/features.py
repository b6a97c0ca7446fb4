"""Backbone features of a dataset's trajectories: the container and its cache, world-neutral.

CLIPT and GCBC see a trajectory through its first and last frame and its instruction, all through
a frozen backbone, so each trajectory needs three backbone vectors (``Features``). Each world's
data module computes them (``nlgoals.data.babyai``: episodes; ``nlgoals.data.tabletop``: language
windows) and saves them here as ``.npz``, keyed by the backbone's digest so a stale cache is never
used; ``nlgoals.data.cached_features`` picks the world of a dataset."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import torch

from nlgoals.atomic import write_atomically
from nlgoals.backbones import Backbone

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
        #: Row i's instruction is ``texts[text_id[i]]`` (the distinct instructions, sorted): what
        #: paraphrase augmentation rewords (``nlgoals.augment``); None where the maker did not say.
        self.texts: np.ndarray | None = arrays.get("texts")
        self.text_id: np.ndarray | None = arrays.get("text_id")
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


#: The arrays a features file holds.
ARRAYS = ("start", "end", "text", "texts", "text_id", "task", "split")


def instruction_table(texts: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(the distinct instructions sorted, each row's index into them) of per-row ``texts``."""
    distinct = sorted(set(texts))
    index = {t: i for i, t in enumerate(distinct)}
    return np.array(distinct, dtype=str), np.array([index[t] for t in texts], dtype=np.int32)


def cached(path: str | os.PathLike, compute) -> Features:
    """The ``Features`` saved at ``path``, or ``compute()``'s, saved there first (atomically). A
    file written before the instructions were stored is computed again."""
    path = Path(path)
    if path.exists():
        with np.load(path) as z:
            if all(k in z for k in ARRAYS):
                return Features(dict(z))
    feats = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: getattr(feats, k) for k in ARRAYS}
    write_atomically(path, lambda tmp: np.savez(tmp, **arrays, frame_size=feats.frame_size, digest=feats.digest))
    return feats
