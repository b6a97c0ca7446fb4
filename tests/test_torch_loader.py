"""The torch side of the loader: batches through DataLoader workers (fork and spawn), the
map-style and iterable datasets agreeing, and disjoint, complete sharding by DDP rank and worker."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

import nlgoals_rs
from nlgoals.data import EpisodeDataset, EpisodeStream, collate, shard_indices
from nlgoals.data.babyai import padding_mask


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("torch") / "ds"
    nlgoals_rs.gen_dataset_main(
        [
            "--preset",
            "babyai-small",
            "--episodes",
            "240",
            "--val-episodes",
            "20",
            "--shards",
            "4",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    return out


def test_map_style_batches_are_channels_first_tensors_matching_the_native_reader(data):
    ds = EpisodeDataset(data, split="train", tile_size=4)
    assert len(ds) == 240
    loader = DataLoader(ds, batch_size=8, shuffle=False, collate_fn=collate)
    batch = next(iter(loader))
    native = nlgoals_rs.Dataset(data).batch(np.arange(8), tile_size=4)
    assert batch["frames"].shape[:3] == (8, native["frames"].shape[1], 3)
    assert batch["frames"].dtype == torch.uint8
    assert torch.equal(batch["frames"].permute(0, 1, 3, 4, 2), torch.from_numpy(native["frames"]))
    assert torch.equal(batch["actions"], torch.from_numpy(native["actions"]))
    assert batch["text"] == native["text"]
    mask = padding_mask(batch["seq_lens"], batch["frames"].shape[1])
    assert mask.sum() == batch["seq_lens"].sum() and mask[:, 0].all()


def test_collating_single_items_equals_fetching_the_batch_whole(data):
    ds = EpisodeDataset(data, tile_size=3)
    idx = [3, 0, 17, 5]
    whole = ds.__getitems__(idx)
    pieces = collate([ds[i] for i in idx])
    assert set(whole) == set(pieces)
    for k, v in whole.items():
        if isinstance(v, list):
            assert v == pieces[k]
        else:
            assert torch.equal(v, pieces[k]), k


@pytest.mark.parametrize("context", ["fork", "spawn"])
def test_workers_read_every_episode_once(data, context):
    ds = EpisodeDataset(data, split="train", tile_size=2, frames="first_last")
    loader = DataLoader(
        ds, batch_size=16, shuffle=True, num_workers=2, collate_fn=collate, multiprocessing_context=context,
        generator=torch.Generator().manual_seed(0), timeout=120,  # a hung worker is an error, not a stall
    )  # fmt: skip
    seen = torch.cat([b["index"] for b in loader])
    assert sorted(seen.tolist()) == list(range(240))
    b = next(iter(loader))
    assert b["frames"].shape == (16, 2, 3, 16, 16) and (b["seq_lens"] == 2).all()


def test_shard_indices_are_disjoint_and_complete_across_ranks_and_workers():
    parts = [
        shard_indices(103, rank=r, world=3, worker=w, workers=2, seed=5, shuffle=True)
        for r in range(3)
        for w in range(2)
    ]
    flat = np.concatenate(parts)
    assert len(flat) == len(set(flat)) == 102  # 103 // 3 per rank: equal steps on every rank
    again = shard_indices(103, rank=1, world=3, worker=0, workers=2, seed=5, shuffle=True)
    assert (again == parts[2]).all()
    assert not (shard_indices(103, rank=1, world=3, worker=0, workers=2, seed=6, shuffle=True) == again).all()
    with pytest.raises(ValueError, match="rank 3 of 3"):
        shard_indices(10, rank=3, world=3, worker=0, workers=1, seed=0, shuffle=False)


def test_the_stream_splits_by_rank_and_worker_and_reshuffles_per_epoch(data):
    per_rank = []
    for rank in range(2):
        stream = EpisodeStream(data, batch_size=10, rank=rank, world_size=2, split="train", tile_size=2, seed=1)
        loader = DataLoader(stream, batch_size=None, num_workers=2, timeout=120)
        per_rank.append(torch.cat([b["index"] for b in loader]).tolist())
    assert not set(per_rank[0]) & set(per_rank[1])
    assert sorted(per_rank[0] + per_rank[1]) == list(range(240))
    stream = EpisodeStream(data, batch_size=10, rank=0, world_size=1, tile_size=2, seed=1)
    first = torch.cat([b["index"] for b in stream]).tolist()
    stream.set_epoch(1)
    second = torch.cat([b["index"] for b in stream]).tolist()
    assert sorted(first) == sorted(second) == list(range(260)) and first != second
    copy = pickle.loads(pickle.dumps(stream))
    assert torch.cat([b["index"] for b in copy]).tolist() == second
    assert len(EpisodeStream(data, batch_size=7, drop_last=True)) == 260 // 7
