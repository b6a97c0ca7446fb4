"""Loader throughput into torch tensors: the thesis reference's loader against ours, in one run.

Reference (spec §3.5, `BabyAIDataset`): the whole pickle in memory, then per episode
`blosc.unpack_array` of its 224x224 frames and `torch.from_numpy`, padded into a batch by repeating
the last frame. Ours: `nlgoals_rs.Dataset.batch` decoding zstd chunks and re-rendering the stored
states in Rust (any tile size), into a fresh numpy buffer that `torch.from_numpy` shares, or into a
reused one (`out=`, padded to the dataset's longest episode). Frames/s count
real (unpadded) frames; "per core" rows use one Rust thread.

    python bench/bench_loader.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import pickle
import platform
import shutil
import tempfile
import time
from pathlib import Path

import blosc
import numpy as np
import torch

import nlgoals_rs

BATCH = 64


def reference_records(ds: nlgoals_rs.Dataset, n: int) -> bytes:
    """The reference's pickle for our first `n` episodes: 224px frames, blosc-packed."""
    records = []
    for i in range(n):
        ep = ds[i]
        frames = ds.render(i, tile_size=28)
        records.append((ep["mission"], ep["level"], blosc.pack_array(frames), list(ep["agent_dir"]), [], []))
    return pickle.dumps(records)


def reference_rate(blob: bytes, batches: int) -> tuple[float, float]:
    t = time.perf_counter()
    records = pickle.loads(blob)
    unpickle = time.perf_counter() - t
    rng = np.random.default_rng(0)
    frames = 0
    t = time.perf_counter()
    for _ in range(batches):
        items = [torch.from_numpy(blosc.unpack_array(records[i][2])) for i in rng.integers(0, len(records), BATCH)]
        steps = max(len(x) for x in items)
        padded = [torch.cat([x, x[-1:].expand(steps - len(x), *x.shape[1:])]) for x in items]
        torch.stack(padded)
        frames += sum(len(x) for x in items)
    return frames / (time.perf_counter() - t), unpickle


def our_rate(ds: nlgoals_rs.Dataset, tile: int, frames: str, threads: int, seconds: float, reuse: bool) -> float:
    rng = np.random.default_rng(0)
    ds.batch(rng.integers(0, len(ds), BATCH), tile_size=tile, frames=frames, threads=threads)  # warm caches
    steps = ds.manifest["splits"]["train"]["length"]["max"] + 1 if frames == "all" else 2
    out = np.empty((BATCH, steps, 8 * tile, 8 * tile, 3), np.uint8) if reuse else None
    if out is not None:  # first touch of the buffer's pages, outside the timing
        ds.batch(rng.integers(0, len(ds), BATCH), tile_size=tile, frames=frames, threads=threads, out=out)
    n, t = 0, time.perf_counter()
    while time.perf_counter() - t < seconds:
        b = ds.batch(rng.integers(0, len(ds), BATCH), tile_size=tile, frames=frames, threads=threads, out=out)
        torch.from_numpy(b["frames"]).permute(0, 1, 4, 2, 3)
        n += int(b["seq_lens"].sum())
    return n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short runs (CI)")
    args = ap.parse_args()
    seconds = 0.5 if args.quick else 3.0
    scratch = Path(tempfile.mkdtemp(prefix="bench-loader-"))
    try:
        out = scratch / "ds"
        nlgoals_rs.gen_dataset_main(
            [
                "--preset",
                "babyai-small",
                "--episodes",
                "20000",
                "--val-episodes",
                "0",
                "--shards",
                "4",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        ds = nlgoals_rs.Dataset(out)
        n_ref = 300 if args.quick else 2000
        blob = reference_records(ds, n_ref)
        ref_fps, unpickle = reference_rate(blob, 5 if args.quick else 40)
        print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}")
        print(f"\nBabyAISmall episodes, batches of {BATCH} random episodes, frames/s into torch tensors\n")
        print("| loader | frame size | frames | threads | frames/s | vs reference |")
        print("|---|---|---|---|---|---|")
        print(f"| reference (blosc + pickle) | 224x224 | all | 1 | {ref_fps:,.0f} | 1x |")
        for tile in (8, 28):
            for frames in ("all", "first_last"):
                for reuse in (False, True):
                    for threads in (1, 0):
                        fps = our_rate(ds, tile, frames, threads, seconds, reuse)
                        px = 8 * tile
                        label = "1" if threads == 1 else str(os.cpu_count())
                        ratio = f"{fps / ref_fps:.1f}x" if (tile, frames) == (28, "all") else ""
                        name = "batch(out=buffer)" if reuse else "batch"
                        row = f"| nlgoals_rs.Dataset.{name} | {px}x{px} | {frames} | {label}"
                        print(f"{row} | {fps:,.0f} | {ratio} |")
        size = len(blob) / n_ref
        print(
            f"\nThe reference also unpickles its whole file first: {unpickle * 1e3:.0f} ms for {n_ref} episodes "
            f"({size / 1e3:.1f} KB each; {size * 740_000 / 1e9:.1f} GB for BabyAISmall, in every worker's memory)."
        )
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
