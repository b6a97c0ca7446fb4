"""BabyAI data for learning: torch datasets of bot demonstrations, decoded and rendered in Rust
(``nlgoals_rs.Dataset``), and the backbone features of their episodes.

Two ways in:

- ``EpisodeDataset``: map-style, for ``DataLoader(ds, batch_size=B, shuffle=True, collate_fn=collate)``.
  Whole batches are fetched in one native call (``__getitems__``), so a batch costs one crossing.
- ``EpisodeStream``: iterable, yields ready batches; splits episodes by DDP rank and by DataLoader
  worker, reshuffles per epoch (``set_epoch``). Use ``DataLoader(stream, batch_size=None)``.

A batch is a dict of tensors: ``frames`` uint8 (B, S, 3, H, W) (a channels-first view),
``directions`` (B, S), ``seq_lens`` (B,), ``task``/``index``/``length`` (B,), ``text`` (list of B
strings) and, with ``frames="all"``, ``actions`` (B, S) int64 and ``rewards`` (B, S) float32. Padding
repeats each sequence's last element; ``seq_lens`` says where it starts, and ``padding_mask`` turns it
into a mask. ``frames="first_last"`` (CLIPT) gives S = 2; ``frames="all"`` (GCBC/RCBC) gives every
state. See ``nlgoals_rs.Dataset.batch`` for the step conventions.

``episode_features``: every episode's first frame, last frame and mission through a backbone, as
``nlgoals.features.Features``, cached.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset, IterableDataset, get_worker_info
from tqdm import tqdm

import nlgoals_rs
from nlgoals.backbones import Backbone
from nlgoals.features import Features, backbone_digest, cached, instruction_table
from nlgoals.reproducibility import pinned_threads


@dataclass
class EpisodeOptions:
    """What each batch holds (passed through to ``nlgoals_rs.Dataset.batch``)."""

    frames: str = "all"
    tile_size: int = 28
    #: Square frames of this size for any grid size (overrides tile_size; needed when a dataset
    #: mixes grid sizes, as babyai-play does: 7x7 PickupDist and 8x8 levels).
    frame_size: int | None = None
    convention: str = "reference"
    text: str = "mission"
    split: str | None = None
    levels: list[str] | None = None
    tasks: list[int] | None = None
    #: Rust threads per batch; None: all cores in the main process, 1 inside a DataLoader worker.
    threads: int | None = None


def _open(path: str, opts: EpisodeOptions) -> nlgoals_rs.Dataset:
    ds = nlgoals_rs.Dataset(path)
    if opts.split is not None or opts.levels is not None or opts.tasks is not None:
        ds = ds.filter(split=opts.split, levels=opts.levels, tasks=opts.tasks)
    return ds


def _threads(opts: EpisodeOptions) -> int:
    if opts.threads is not None:
        return opts.threads
    return 1 if get_worker_info() is not None else 0


def _to_torch(batch: dict) -> dict:
    out = {}
    for k, v in batch.items():
        if isinstance(v, np.ndarray):
            t = torch.from_numpy(v)
            out[k] = t.permute(0, 1, 4, 2, 3) if k == "frames" else t
        else:
            out[k] = v
    return out


def _fetch(ds: nlgoals_rs.Dataset, indices, o: EpisodeOptions) -> dict:
    """One native batch call with the options, as torch tensors."""
    batch = ds.batch(
        np.asarray(indices, dtype=np.int64),
        tile_size=o.tile_size,
        frame_size=o.frame_size,
        frames=o.frames,
        convention=o.convention,
        text=o.text,
        threads=_threads(o),
    )
    return _to_torch(batch)


def padding_mask(seq_lens: torch.Tensor, steps: int) -> torch.Tensor:
    """(B, steps) bool, True on real (not padded) positions."""
    return torch.arange(steps, device=seq_lens.device)[None, :] < seq_lens[:, None]


class EpisodeDataset(Dataset):
    """Map-style dataset: item ``i`` is episode ``i`` of the (filtered) dataset as a batch of one.

    Picklable and fork-safe: the native reader re-opens by path in each process; shards are
    memory-mapped, so workers share the page cache instead of copying data.
    """

    def __init__(self, path: str | os.PathLike, **options):
        self.path = os.fspath(path)
        self.options = EpisodeOptions(**options)
        self._ds = _open(self.path, self.options)

    def __len__(self) -> int:
        return len(self._ds)

    def __getitem__(self, i: int) -> dict:
        return self.__getitems__([i])

    def __getitems__(self, indices: Sequence[int]) -> dict:
        return _fetch(self._ds, indices, self.options)

    @property
    def native(self) -> nlgoals_rs.Dataset:
        """The underlying ``nlgoals_rs.Dataset`` view."""
        return self._ds

    def __getstate__(self):
        return {"path": self.path, "options": self.options}

    def __setstate__(self, state):
        self.path, self.options = state["path"], state["options"]
        self._ds = _open(self.path, self.options)


def collate(items: dict | list[dict]) -> dict:
    """Collate for ``DataLoader``: a batch fetched whole (``__getitems__``) passes through; a list
    of single-episode batches is padded (repeating each last element) and concatenated."""
    if isinstance(items, dict):
        return items
    steps = max(int(it["frames"].shape[1]) for it in items)
    out = {}
    for k in items[0]:
        vals = [it[k] for it in items]
        if isinstance(vals[0], list):
            out[k] = [x for v in vals for x in v]
        elif vals[0].dim() >= 2:
            padded = []
            for v in vals:
                extra = steps - v.shape[1]
                if extra:
                    v = torch.cat([v, v[:, -1:].expand(-1, extra, *v.shape[2:])], dim=1)
                padded.append(v)
            out[k] = torch.cat(padded)
        else:
            out[k] = torch.cat(vals)
    return out


def _dist_rank_world() -> tuple[int, int]:
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        return torch.distributed.get_rank(), torch.distributed.get_world_size()
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))


def shard_indices(n: int, *, rank: int, world: int, worker: int, workers: int, seed: int, shuffle: bool) -> np.ndarray:
    """The episode ids one (rank, worker) reads in an epoch: a seeded permutation, cut into
    ``world`` equal parts (the remainder dropped, so every rank runs the same number of steps),
    then dealt round-robin to the rank's workers. Disjoint across all (rank, worker) pairs."""
    if not (0 <= rank < world and 0 <= worker < workers):
        raise ValueError(f"rank {rank} of {world}, worker {worker} of {workers}: out of range")
    order = np.random.default_rng(seed).permutation(n) if shuffle else np.arange(n)
    per_rank = n // world
    mine = order[rank * per_rank : (rank + 1) * per_rank]
    return mine[worker::workers]


class EpisodeStream(IterableDataset):
    """Iterable dataset of ready batches, split by DDP rank and DataLoader worker.

    ``rank``/``world_size`` default to ``torch.distributed`` (or ``RANK``/``WORLD_SIZE``).
    Call ``set_epoch(e)`` before each epoch to reshuffle (the order is a function of seed and epoch,
    identical on every rank).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        batch_size: int,
        *,
        shuffle: bool = True,
        seed: int = 0,
        drop_last: bool = False,
        rank: int | None = None,
        world_size: int | None = None,
        **options,
    ):
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.path = os.fspath(path)
        self.batch_size, self.shuffle, self.seed, self.drop_last = batch_size, shuffle, seed, drop_last
        self.rank, self.world_size = rank, world_size
        self.options = EpisodeOptions(**options)
        self.epoch = 0
        self._ds = _open(self.path, self.options)

    def set_epoch(self, epoch: int) -> None:
        """Reshuffle for ``epoch``."""
        self.epoch = epoch

    def _indices(self) -> np.ndarray:
        rank, world = _dist_rank_world()
        rank = self.rank if self.rank is not None else rank
        world = self.world_size if self.world_size is not None else world
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info is not None else (0, 1)
        return shard_indices(
            len(self._ds),
            rank=rank,
            world=world,
            worker=worker,
            workers=workers,
            seed=self.seed + self.epoch,
            shuffle=self.shuffle,
        )

    def __len__(self) -> int:
        """Batches per epoch for this rank read by one worker (with W workers each cuts its own
        last batch, so there can be up to W - 1 more, or with ``drop_last`` fewer)."""
        _, world = _dist_rank_world()
        world = self.world_size if self.world_size is not None else world
        n = len(self._ds) // world
        return n // self.batch_size if self.drop_last else -(-n // self.batch_size)

    def __iter__(self) -> Iterator[dict]:
        idx = self._indices()
        for start in range(0, len(idx), self.batch_size):
            chunk = idx[start : start + self.batch_size]
            if self.drop_last and len(chunk) < self.batch_size:
                return
            yield _fetch(self._ds, chunk, self.options)

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["_ds"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._ds = _open(self.path, self.options)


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
    texts: list[str] = []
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
        texts.extend(b["text"])
    distinct, text_id = instruction_table(texts)
    return Features(
        {
            "start": start,
            "end": end,
            "text": txt,
            "texts": distinct,
            "text_id": text_id,
            "task": info["task"],
            "split": info["split"],
            "frame_size": frame_size,
            "digest": backbone_digest(backbone),
        }
    )


def episode_features(
    backbone: Backbone, data: str | os.PathLike, cache_dir: str | os.PathLike, *, frame_size: int = 64, **kw
) -> Features:
    """``encode_dataset``, cached in ``cache_dir`` under the dataset's and backbone's digests."""
    manifest = Path(data) / "manifest.json"
    data_key = hashlib.sha256(manifest.read_bytes()).hexdigest()[:12] if manifest.exists() else "nomanifest"
    text = kw.get("text", "mission")
    path = Path(cache_dir) / f"features-{data_key}-{backbone_digest(backbone)}-{frame_size}-{text}.npz"
    return cached(path, lambda: encode_dataset(backbone, data, frame_size=frame_size, **kw))
