"""Data: torch-ready views of the generated MCAP shards (``gen-dataset`` / ``python -m nlgoals.gen``),
one module per world (``babyai``, ``tabletop``), and their backbone features by world (``world``);
CALVIN's on-disk format, read (``calvin``) and written from our shards (``calvin_export``)."""

from nlgoals.data.babyai import EpisodeDataset, EpisodeStream, collate, shard_indices
from nlgoals.data.world import cached_features, world_of

__all__ = ["EpisodeDataset", "EpisodeStream", "cached_features", "collate", "shard_indices", "world_of"]
