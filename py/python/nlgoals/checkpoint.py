"""The project's torch files (backbones, CLIPT and policy checkpoints): written atomically and
tagged with the kind of thing they hold, read back with errors that name the file."""

from __future__ import annotations

import os

import torch

from nlgoals.atomic import write_atomically


def save_checkpoint(data: dict, path: str | os.PathLike) -> None:
    """``torch.save(data, path)`` through a temporary file, so ``path`` is never half-written."""
    write_atomically(path, lambda tmp: torch.save(data, tmp))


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


def read_kind(path: str | os.PathLike, what: str, kinds) -> dict:
    """The checkpoint at ``path``, which must be tagged with one of ``kinds`` (its ``"kind"``
    field); errors name the file, what was expected and what it holds."""
    data = read_checkpoint(path, what, "kind")
    if data["kind"] not in kinds:
        raise ValueError(f"{path} is not a {what} (it holds {data['kind']!r}; expected one of {sorted(kinds)})")
    return data
