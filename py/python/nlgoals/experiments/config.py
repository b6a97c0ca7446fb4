"""Experiment configurations: JSON files (``nlgoals/configs/``) <-> nested dataclasses."""

from __future__ import annotations

import dataclasses
import json
import typing
from importlib import resources
from pathlib import Path


def from_dict(cls, data: dict, where: str = ""):
    """Build dataclass ``cls`` from ``data``, recursing into dataclass fields; unknown keys are an
    error naming the key (a typo must not silently fall back to a default)."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{where or cls.__name__}: unknown field(s) {unknown}; expected some of {sorted(names)}")
    kwargs = {}
    for key, value in data.items():
        hint = hints[key]
        if dataclasses.is_dataclass(hint) and isinstance(value, dict):
            value = from_dict(hint, value, f"{where}.{key}" if where else key)
        kwargs[key] = value
    return cls(**kwargs)


def merge(base: dict, override: dict) -> dict:
    """``override`` on top of ``base``, recursively for nested dicts."""
    out = dict(base)
    for k, v in override.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def preset(name: str) -> dict:
    """A packaged configuration file ``nlgoals/configs/<name>.json`` as a dict."""
    path = resources.files("nlgoals").joinpath("configs", f"{name}.json")
    if not path.is_file():
        available = sorted(p.name[:-5] for p in resources.files("nlgoals").joinpath("configs").iterdir())
        raise ValueError(f"no packaged config {name!r}; available: {available}")
    return json.loads(path.read_text())


def load_file(path: str | Path) -> dict:
    """A JSON configuration file as a dict, with errors naming the file."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"config file {path} does not exist") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"config file {path}: invalid JSON at line {e.lineno}: {e.msg}") from None
