"""Configuration files <-> nested dataclasses: packaged presets (``nlgoals/configs/``), JSON
overrides merged on top, and validation errors that name the offending field.

At the bottom of the import graph: it imports nothing from ``nlgoals``, so any layer may use it."""

from __future__ import annotations

import dataclasses
import json
import typing
from importlib import resources
from pathlib import Path


def _default(f: dataclasses.Field):
    """A field's default value (``MISSING`` when it has none)."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


def from_dict(cls, data: dict, where: str = ""):
    """Build dataclass ``cls`` from ``data``, recursing into dataclass fields; unknown keys are an
    error naming the key (a typo must not silently fall back to a default).

    A nested dataclass given in part keeps the rest of its field's default, not of its class: an
    experiment whose ``train`` defaults to the thesis' network stays so when a file sets ``train.lr``."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"{where or cls.__name__}: unknown field(s) {unknown}; expected some of {sorted(fields)}")
    kwargs = {}
    for key, value in data.items():
        hint = _dataclass_of(hints[key])
        if hint is not None and isinstance(value, dict):
            default = _default(fields[key])
            if dataclasses.is_dataclass(default):
                value = merge(dataclasses.asdict(default), value)
            value = from_dict(hint, value, f"{where}.{key}" if where else key)
        kwargs[key] = value
    return cls(**kwargs)


def _dataclass_of(hint):
    """The dataclass a field holds (``X`` or ``X | None``), or None."""
    if dataclasses.is_dataclass(hint):
        return hint
    classes = [a for a in typing.get_args(hint) if dataclasses.is_dataclass(a)]
    return classes[0] if len(classes) == 1 else None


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
        configs = resources.files("nlgoals").joinpath("configs").iterdir()
        available = sorted(p.name[:-5] for p in configs if p.name.endswith(".json"))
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


def load_preset(cls, name: str, config_file: str | Path | None = None, overrides: dict | None = None):
    """Dataclass ``cls`` from the packaged preset ``name``, with the JSON file ``config_file``
    (``--config``) and then ``overrides`` merged on top."""
    d = preset(name)
    if config_file:
        d = merge(d, load_file(config_file))
    if overrides:
        d = merge(d, overrides)
    return from_dict(cls, d)


def extend(cls, base, **fields):
    """A ``cls`` built from the fields of ``base`` (an instance of a dataclass ``cls`` extends, e.g. a
    run's config from an experiment's hyperparameters) and ``fields`` (the run's own, or overrides)."""
    if not isinstance(base, tuple(c for c in cls.__mro__ if dataclasses.is_dataclass(c) and c is not cls)):
        raise TypeError(f"{cls.__name__} does not extend {type(base).__name__}")
    inherited = {f.name: getattr(base, f.name) for f in dataclasses.fields(base) if f.init}
    return cls(**(inherited | fields))
