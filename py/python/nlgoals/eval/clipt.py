"""CLIPT sanity checks (thesis §4.2.2, Table 4.3, Fig 4.2; spec §1.6).

Embeddings of a random sample of held-out (trajectory, instruction) pairs are compared: the
similarity matrix is texts x trajectories (cosine); top-k accuracy is the share of texts whose own
trajectory is among the k most similar. The sample is drawn with a seed, unlike the reference.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional

from nlgoals.features import Features

TOP_K = (1, 3, 5, 10, 20, 50)


@torch.no_grad()
def embeddings(clipt, features: Features, ids: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """Normalised (visual, textual) trajectory embeddings of episodes ``ids``."""
    start, end, text = (features.torch(k, ids) for k in ("start", "end", "text"))
    v = functional.normalize(clipt.visual(start, end), dim=-1)
    t = functional.normalize(clipt.textual(text, start), dim=-1)
    return v, t


def sample_ids(features: Features, n: int = 256, seed: int = 0, split: str = "val") -> np.ndarray:
    """A seeded sample of ``n`` episodes of ``split`` (the dataset's held-out episodes)."""
    ids = features.ids(split)
    if len(ids) < n:
        raise ValueError(f"split {split!r} has {len(ids)} episodes, fewer than the sample of {n}")
    return np.sort(np.random.default_rng(seed).choice(ids, size=n, replace=False))


def similarity(clipt, features: Features, ids: np.ndarray) -> np.ndarray:
    """Texts x trajectories cosine similarity (rows: instructions)."""
    v, t = embeddings(clipt, features, ids)
    return (t @ v.T).numpy()


def top_k_accuracy(sim: np.ndarray, ks=TOP_K) -> dict[int, float]:
    """For each k, the share of rows i whose column i is among the row's k largest entries (a
    tie with the true entry counts against it, so constant rows score 1/n, not 1)."""
    diag = np.diag(sim)[:, None]
    rank = (sim > diag).sum(axis=1) + (sim == diag).sum(axis=1) - 1  # strictly better or tied others
    return {k: float((rank < k).mean()) for k in ks}


def plot_similarity(sim: np.ndarray, path, title: str) -> None:
    """Fig 4.2-style heatmaps: the row-softmaxed probability and the similarity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prob = np.exp(sim - sim.max(axis=1, keepdims=True))
    prob /= prob.sum(axis=1, keepdims=True)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6))
    for ax, m, name, kw in (
        (axes[0], prob, "softmaxed probability", {"cmap": "Reds"}),
        (axes[1], sim, "cosine similarity", {"cmap": "Reds", "vmin": -1, "vmax": 1}),
    ):
        im = ax.imshow(m, **kw)
        ax.set_title(name)
        ax.set_xlabel("trajectory")
        ax.set_ylabel("instruction")
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def top_k_table(rows: dict[str, dict[int, float]], ks=TOP_K) -> str:
    """A markdown table: one row per variant, one column per k."""
    head = "| variant | " + " | ".join(f"top-{k}" for k in ks) + " |"
    sep = "|---|" + "---|" * len(ks)
    lines = [head, sep]
    for name, acc in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{acc[k]:.3f}" for k in ks) + " |")
    return "\n".join(lines)
