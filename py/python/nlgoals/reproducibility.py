"""Bit-reproducible CPU computation: the same bits whatever ``torch.get_num_threads()`` says.

At a fixed thread count torch's CPU kernels give the same bits run after run. Across thread
counts they do not: MKL's ``sgemm`` splits some small products (a GRU's shrinking packed time
steps, a handful of new texts) differently with 1, 2 or 3 threads, and oneDNN's convolution
weight gradient splits the batch between threads (3 or 5 threads differ from 1, 2, 4 and 8).
MKL's strict CNR mode, which promises thread-count-independent GEMMs, holds only on Intel CPUs'
AVX2/AVX-512 code paths; on this project's AMD machine small GEMMs still differ under it.

So the small models whose training must be reproducible (the embedded backbone, its features,
CLIPT) run on one intra-op thread, whatever the caller set: ``pinned_threads``. ``import
nlgoals`` also turns on MKL's CNR mode (``MKL_CBWR=AUTO``), MKL's documented condition for
run-to-run reproducibility at a fixed thread count (memory alignment then changes nothing).
"""

from __future__ import annotations

import contextlib

import torch


@contextlib.contextmanager
def pinned_threads(threads: int | None):
    """Run the block on ``threads`` intra-op threads (None: leave torch's setting), restoring the
    caller's count afterwards."""
    before = torch.get_num_threads()
    if threads is None or threads == before:
        yield
        return
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)
