"""Writing a file so that no reader ever sees half of it: into a temporary file beside it, then a
rename over it (atomic on POSIX). An interrupted run leaves the old file or none, never a torn one."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


def write_atomically(path: str | os.PathLike, write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` to fill a temporary file beside ``path``, then rename it to ``path``.
    The temporary name is unique per process (DDP ranks and parallel tests may race) and keeps the
    suffix, so writers that add one (``np.save``: ``.npy``) write exactly ``tmp``."""
    path = Path(path)
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp{path.suffix}")
    write(tmp)
    tmp.replace(path)
    return path
