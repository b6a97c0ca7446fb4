"""Paraphrase augmentation with the training side of a world's word split (``nlgoals.rewording``).

``TextBank``: the backbone's text features of every instruction of a features file and of
``variants - 1`` training-side rewordings of each (row 0 the instruction itself), computed once and
cached beside the features. CLIPT (``clipt.augment``) and GCBC's textual goals
(``train.text_augment``) draw from it: each training pair's instruction is, with the switch's
probability, replaced by one of its rewordings, drawn from the run's seeded stream. Held-out words
never enter a bank, so the held-out-word evaluation stays unseen.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch

from nlgoals.atomic import write_atomically
from nlgoals.features import Features, backbone_digest, instruction_table
from nlgoals.rewording import load_split, variants

#: Rewordings per instruction in a bank (the original included).
VARIANTS = 16
#: The seed of the banks' rewording streams (the same bank for every run of a dataset).
BANK_SEED = 20_261_225


def check_probability(name: str, p: float) -> None:
    """An augmentation switch is a probability."""
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {p}")


class TextBank:
    """Text features (n_instructions, ``variants``, d) of a features file's instructions and their
    training-side rewordings; ``draw`` picks a row per training pair."""

    def __init__(self, features: np.ndarray, texts: list[list[str]], text_id: np.ndarray):
        self.features = torch.from_numpy(features).float()
        #: texts[i][k]: instruction i's rewording k (k = 0: the instruction).
        self.texts = texts
        self.text_id = text_id

    @classmethod
    def of_features(cls, backbone, feats: Features, world: str, cache_dir: str | Path | None = None) -> TextBank:
        """The bank of a features file's instructions (rows indexed like the features)."""
        if feats.texts is None or feats.text_id is None:
            raise ValueError("paraphrase augmentation needs features that store their instructions (recompute them)")
        return cls.build(backbone, [str(t) for t in feats.texts], feats.text_id, world, cache_dir)

    @classmethod
    def of_rows(cls, backbone, texts: list[str], world: str, cache_dir: str | Path | None = None) -> TextBank:
        """The bank of per-row instructions ``texts`` (row i is ``texts[i]``)."""
        distinct, text_id = instruction_table(texts)
        return cls.build(backbone, [str(t) for t in distinct], text_id, world, cache_dir)

    @classmethod
    def build(
        cls,
        backbone,
        distinct: list[str],
        text_id: np.ndarray,
        world: str,
        cache_dir: str | Path | None = None,
        k: int = VARIANTS,
    ) -> TextBank:
        """The bank of instructions ``distinct`` (row r's is ``distinct[text_id[r]]``) through
        ``backbone``, cached in ``cache_dir`` under the backbone's and the rewordings' digests."""
        split = load_split(world)
        texts = [variants(split, t, k, BANK_SEED) for t in distinct]
        key = hashlib.sha256("\n".join(s for row in texts for s in row).encode()).hexdigest()[:16]
        path = None
        if cache_dir is not None:
            path = Path(cache_dir) / f"textbank-{backbone_digest(backbone)}-{key}.npy"
            if path.exists():
                return cls(np.load(path), texts, text_id)
        flat = [s for row in texts for s in row]
        with torch.no_grad():
            out = [backbone.encode_text(flat[lo : lo + 512]).float().cpu().numpy() for lo in range(0, len(flat), 512)]
        array = np.concatenate(out).reshape(len(texts), k, -1).astype(np.float32)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomically(path, lambda tmp: np.save(tmp, array))
        return cls(array, texts, text_id)

    def draw(self, rows, p: float, rng: np.random.Generator) -> torch.Tensor:
        """Text features of the feature rows ``rows``: each one's instruction, or with probability
        ``p`` one of its rewordings (uniformly), drawn from ``rng``."""
        rows = np.asarray(rows)
        k = self.features.shape[1]
        pick = rng.integers(1, k, size=len(rows)) if k > 1 else np.zeros(len(rows), np.int64)
        pick = np.where(rng.random(len(rows)) < p, pick, 0)
        return self.features[torch.from_numpy(self.text_id[rows].astype(np.int64)), torch.from_numpy(pick)]
