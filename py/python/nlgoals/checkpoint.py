"""Reading the project's torch files (backbones, CLIPT and policy checkpoints) with errors that
name the file."""

from __future__ import annotations

import os

import torch


def read_checkpoint(path: str | os.PathLike, what: str, key: str) -> dict:
    """The dict saved at ``path``; errors say which file and what was expected (``what``, with
    the field ``key`` every such file has)."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=False)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} {path} does not exist") from None
    except Exception as e:  # not a torch file, truncated, ...
        raise ValueError(f"{path} is not a readable {what} ({type(e).__name__}: {e})") from None
    if not isinstance(data, dict) or key not in data:
        raise ValueError(f"{path} is not a {what} (no {key!r} field)")
    return data
