"""Data: torch datasets over the generated MCAP shards (``gen-dataset`` / ``python -m nlgoals.gen``)."""

from nlgoals.data.episodes import EpisodeDataset, EpisodeStream, collate, shard_indices

__all__ = ["EpisodeDataset", "EpisodeStream", "collate", "shard_indices"]
