"""The project's torch files (backbones, CLIPT and policy checkpoints): written atomically and
tagged with the kind of thing they hold, read back with errors that name the file.

Reading never runs code from the file: checkpoints are loaded with ``torch.load(weights_only=True)``,
whose unpickler accepts only tensors, numbers, strings and containers of them, so a shared
checkpoint carrying a malicious pickle is refused instead of executed. Everything a checkpoint
holds is such data (NumPy generators are stored as their ``bit_generator.state`` dicts,
``generator_state``). A file written before this (with pickled NumPy objects) is refused with a
message naming ``nlgoals convert-checkpoint``, which rewrites it once after you say you trust it."""

from __future__ import annotations

import os
import pickle

import numpy as np
import torch

from nlgoals.atomic import write_atomically


class UnsafeCheckpointError(ValueError):
    """A file that holds more than data (Python objects a safe load will not build)."""


def save_checkpoint(data: dict, path: str | os.PathLike) -> None:
    """``torch.save(data, path)`` through a temporary file, so ``path`` is never half-written."""
    write_atomically(path, lambda tmp: torch.save(data, tmp))


def generator_state(rng: np.random.Generator) -> dict:
    """A NumPy generator as plain data (its bit generator's name and state), for a checkpoint."""
    return rng.bit_generator.state


def restore_generator(state) -> np.random.Generator:
    """The generator ``generator_state`` saved (or, from a converted old file, the same)."""
    if isinstance(state, np.random.Generator):
        return state
    if not isinstance(state, dict) or "bit_generator" not in state:
        raise ValueError(f"not a saved NumPy generator state: {type(state).__name__}")
    bit = getattr(np.random, state["bit_generator"], None)
    if bit is None or not isinstance(bit, type) or not issubclass(bit, np.random.BitGenerator):
        raise ValueError(f"unknown NumPy bit generator {state['bit_generator']!r}")
    gen = bit()
    gen.state = state
    return np.random.Generator(gen)


def read_checkpoint(path: str | os.PathLike, what: str, key: str) -> dict:
    """The dict saved at ``path``, loaded without unpickling arbitrary objects; errors say which
    file and what was expected (``what``, with the field ``key`` every such file has)."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} {path} does not exist") from None
    except pickle.UnpicklingError as e:
        # A pickle that names a class or function: something a safe load will not build. Any other
        # failure (bytes that are no pickle at all) is an unreadable file.
        if "Weights only load failed" in str(e) and "Unsupported global" in str(e):
            first = next((ln.strip() for ln in str(e).splitlines() if "Unsupported" in ln), str(e).splitlines()[0])
            raise UnsafeCheckpointError(
                f"{path} holds Python objects that a safe load refuses ({first}). A checkpoint from this "
                f"project written before safe loading can be rewritten once, if you trust where it came "
                f"from: `nlgoals convert-checkpoint --trust {path}`"
            ) from None
        raise ValueError(f"{path} is not a readable {what} (UnpicklingError: {e})") from None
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


def _as_data(value):
    """``value`` with every NumPy generator replaced by its state and NumPy arrays and scalars by
    tensors and Python numbers (what an old checkpoint needs to load safely)."""
    if isinstance(value, np.random.Generator):
        return generator_state(value)
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return type(value)((k, _as_data(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return type(value)(_as_data(v) for v in value)
    return value


def convert_checkpoint(path: str | os.PathLike, out: str | os.PathLike | None = None, *, trust: bool = False) -> str:
    """Rewrite an old checkpoint (``path``) so it loads safely, into ``out`` (default: in place).
    This one load unpickles the file, which runs any code it carries: ``trust`` says you know
    where it came from. Returns the path written."""
    if not trust:
        raise UnsafeCheckpointError(
            f"converting {path} unpickles it, which runs any code it carries; pass trust=True "
            "(`--trust`) only for a file whose origin you trust"
        )
    data = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(data, dict) or "kind" not in data:
        raise ValueError(f"{path} is not a checkpoint of this project (no 'kind' field)")
    out = str(out or path)
    save_checkpoint(_as_data(data), out)
    read_checkpoint(out, "converted checkpoint", "kind")  # it must now load safely
    return out


def add_arguments(p) -> None:
    """``nlgoals convert-checkpoint`` flags."""
    p.add_argument("path", help="a checkpoint written before safe loading")
    p.add_argument("--out", default=None, help="where to write the converted file (default: in place)")
    p.add_argument(
        "--trust", action="store_true", help="required: this one load unpickles the file, running any code it holds"
    )
    p.set_defaults(run=_run)


def _run(args) -> int:
    try:
        out = convert_checkpoint(args.path, args.out, trust=args.trust)
    except UnsafeCheckpointError as e:
        print(f"error: {e}")
        return 2
    print(f"wrote {out}; it loads without unpickling code")
    return 0
