"""Reading pickled ``.npy`` files (CALVIN's ``auto_lang_ann.npy``, ``embeddings.npy``, ``scene_info.npy``)
without running code from them.

``np.load(..., allow_pickle=True)`` runs whatever the pickle names, so a planted file could run any
command. :func:`load_npy` reads the pickle with an unpickler that admits only data: numpy arrays,
dtypes and scalars, Python's builtin containers and scalars, and OmegaConf's ``ListConfig`` /
``DictConfig``. CALVIN's writer stores its annotations as those (and, through their parent links,
the config they came from). Anything else is refused with an error naming the file and the global.
The OmegaConf containers become plain lists and dicts, so reading needs no ``omegaconf``.
"""

from __future__ import annotations

import os
import pickle
from collections import OrderedDict, defaultdict
from pathlib import Path

import numpy as np

#: Globals a data pickle may name: numpy's reconstructors and Python's plain types.
_SAFE = {
    ("builtins", n): getattr(__import__("builtins"), n)
    for n in ("list", "dict", "tuple", "set", "frozenset", "int", "float", "complex", "bool", "str", "bytes")
}
_SAFE.update(
    {
        ("collections", "defaultdict"): defaultdict,
        ("collections", "OrderedDict"): OrderedDict,
        ("numpy", "ndarray"): np.ndarray,
        ("numpy", "dtype"): np.dtype,
    }
)
_MULTIARRAY = (getattr(np, "_core", None) or np.core).multiarray
for _module in ("numpy.core.multiarray", "numpy._core.multiarray"):  # numpy 1 and 2 name it differently
    _SAFE[(_module, "_reconstruct")] = _MULTIARRAY._reconstruct
    _SAFE[(_module, "scalar")] = _MULTIARRAY.scalar


class UnsafePickleError(ValueError):
    """A pickle named a global that is not plain data."""


class _Stand:
    """An OmegaConf object as read: its pickled state, converted to plain data after loading."""

    def __init__(self, *args, **kwargs) -> None:
        self.state: dict = {}

    def __setstate__(self, state) -> None:
        self.state = state if isinstance(state, dict) else {"state": state}


class _ListConfig(_Stand):
    pass


class _DictConfig(_Stand):
    pass


class _Node(_Stand):
    pass


class _Metadata(_Stand):
    pass


class _TypingAny:
    pass


_OMEGACONF = {
    ("omegaconf.listconfig", "ListConfig"): _ListConfig,
    ("omegaconf.dictconfig", "DictConfig"): _DictConfig,
    ("omegaconf.base", "ContainerMetadata"): _Metadata,
    ("omegaconf.base", "Metadata"): _Metadata,
    ("typing", "Any"): _TypingAny,
    **{
        ("omegaconf.nodes", n): _Node
        for n in ("AnyNode", "StringNode", "IntegerNode", "FloatNode", "BooleanNode", "BytesNode", "PathNode")
    },
}


class _DataUnpickler(pickle.Unpickler):
    def __init__(self, f, path: Path) -> None:
        super().__init__(f)
        self.path = path

    def find_class(self, module: str, name: str):
        found = _SAFE.get((module, name)) or _OMEGACONF.get((module, name))
        if found is None and module == "numpy.dtypes" and name.endswith("DType"):
            found = getattr(np.dtypes, name, None)  # numpy 2 pickles a dtype's class by name
        if found is None:
            raise UnsafePickleError(
                f"{self.path}: refusing to unpickle {module}.{name}: only numpy arrays, builtin containers and "
                "OmegaConf lists/dicts are read from a data file"
            )
        return found


def _plain(x, seen: dict):
    """``x`` with the OmegaConf stand-ins replaced by lists, dicts and their values."""
    key = id(x)
    if key in seen:
        return seen[key]
    if isinstance(x, _ListConfig):
        out: list = []
        seen[key] = out
        out.extend(_plain(v, seen) for v in (x.state.get("_content") or []))
        return out
    if isinstance(x, _DictConfig):
        out_d: dict = {}
        seen[key] = out_d
        for k, v in (x.state.get("_content") or {}).items():
            out_d[k] = _plain(v, seen)
        return out_d
    if isinstance(x, _Node):
        return _plain(x.state.get("_val"), seen)
    if isinstance(x, dict):
        out_d = type(x)() if type(x) in (dict, OrderedDict) else {}
        seen[key] = out_d
        for k, v in x.items():
            out_d[k] = _plain(v, seen)
        return out_d
    if isinstance(x, (list, tuple)):
        vals = [_plain(v, seen) for v in x]
        return vals if isinstance(x, list) else tuple(vals)
    if isinstance(x, np.ndarray) and x.dtype == object:
        out_a = np.empty(x.shape, dtype=object)
        for i, v in enumerate(x.flat):
            out_a.flat[i] = _plain(v, seen)
        return out_a
    return x


def load_npy(path: str | os.PathLike, *, pickled: bool = False):
    """The array in ``path``; with ``pickled``, an object array's pickle read as data only
    (a 0-d object array gives its item). Raises ``FileNotFoundError``, ``ValueError`` (including
    :class:`UnsafePickleError`) or ``OSError``/``EOFError`` for unreadable files."""
    path = Path(path)
    with open(path, "rb") as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        elif version in ((2, 0), (3, 0)):
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise ValueError(f"{path}: .npy format version {version} is not supported")
        if not dtype.hasobject:
            f.seek(0)
            return np.load(f, allow_pickle=False)
        if not pickled:
            raise ValueError(f"{path}: holds pickled objects where an array of numbers was expected")
        try:
            a = _DataUnpickler(f, path).load()
        except UnsafePickleError:
            raise
        except (pickle.UnpicklingError, AttributeError, TypeError, IndexError, KeyError) as e:
            raise ValueError(f"{path}: not a readable pickle ({e})") from None
    if not isinstance(a, np.ndarray) or a.shape != tuple(shape):
        raise ValueError(f"{path}: the pickle does not hold the {shape} array its header declares")
    a = _plain(a, {})
    return a.item() if a.shape == () else a
