"""Training loops over the generated datasets (issue 6): behaviour cloning of CBC policies."""

from nlgoals.train.cbc import CBCTrainConfig, load_checkpoint, train_cbc

__all__ = ["CBCTrainConfig", "load_checkpoint", "train_cbc"]
