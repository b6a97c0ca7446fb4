"""Dataset generation: the thesis reference's procedure against `gen-dataset`, in one run.

Reference (spec §3.3, `make_agent_demos.py`): per episode a fresh Minigrid env with
`RGBImgObsWrapper(tile_size=28)`, `reset(seed)`, Minigrid's `BabyAIBot` until one step past
success, the 224x224 frames `blosc.pack_array`ed, the records pickled. Ours: `gen-dataset` writing
zstd MCAP shards of symbolic states (frames are re-rendered at load time, at any size). Both on one
core, on the same stock levels (the thesis' custom levels exist only in the reference's code); then
the headline: the full BabyAISmall dataset (700,000 + 40,000) on every core.

    python bench/bench_gen.py [--quick]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import pickle
import platform
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import blosc
import gymnasium as gym
import minigrid  # noqa: F401
import numpy as np
from minigrid.utils.baby_ai_bot import BabyAIBot
from minigrid.wrappers import RGBImgObsWrapper

ROOT = Path(__file__).resolve().parents[1]
LEVELS = ["BabyAI-GoToObj-v0", "BabyAI-GoToLocal-v0"]


def reference_episode(level: str, seed: int):
    env = RGBImgObsWrapper(gym.make(level, highlight=False), tile_size=28)
    with contextlib.redirect_stdout(io.StringIO()):
        obs, _ = env.reset(seed=seed)
    bot = BabyAIBot(env.unwrapped)
    frames, dirs, actions, rewards = [], [], [], []
    final = False
    while True:
        action = bot.replan()
        before = obs
        obs, reward, terminated, truncated, _ = env.step(action)
        frames.append(before["image"])
        dirs.append(int(before["direction"]))
        actions.append(int(action))
        rewards.append(float(reward))
        if final:
            break
        final = terminated or truncated
    return (env.unwrapped.mission, level, blosc.pack_array(np.stack(frames)), dirs, actions, rewards)


def reference(n: int) -> tuple[float, int]:
    rng = np.random.default_rng(0)
    t = time.perf_counter()
    records = [reference_episode(str(rng.choice(LEVELS)), seed) for seed in range(n)]
    dt = time.perf_counter() - t
    return dt / n, len(pickle.dumps(records))


def gen_dataset() -> Path:
    subprocess.run(["cargo", "build", "--release", "-q", "--bin", "gen-dataset"], cwd=ROOT, check=True)
    return ROOT / "target" / "release" / "gen-dataset"


def ours(binary: Path, out: Path, flags: list[str]) -> tuple[float, int]:
    shutil.rmtree(out, ignore_errors=True)
    t = time.perf_counter()
    subprocess.run([binary, *flags, "--out", out, "--quiet"], check=True, capture_output=True)
    dt = time.perf_counter() - t
    return dt, sum(p.stat().st_size for p in out.iterdir())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes (CI)")
    ap.add_argument("--out", type=Path, default=None, help="scratch directory (default: a temp dir)")
    args = ap.parse_args()
    n_ref = 30 if args.quick else 300
    n_ours = 20_000 if args.quick else 200_000
    full = (70_000, 4_000) if args.quick else (700_000, 40_000)
    binary = gen_dataset()
    scratch = args.out or Path(tempfile.mkdtemp(prefix="bench-gen-"))
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")

    ref_s, ref_bytes = reference(n_ref)
    levels = ",".join(LEVELS)
    one_core = ["--levels", levels, "--episodes", str(n_ours), "--val-episodes", "0", "--shards", "4", "--workers", "1"]
    dt, size = ours(binary, scratch / "one-core", one_core)
    our_s = dt / n_ours
    print(f"\n## One core, {' + '.join(LEVELS)} (equal weights)\n")
    print("| | per episode | bytes per episode | episodes |")
    print("|---|---|---|---|")
    ref_b, our_b = ref_bytes / n_ref, size / n_ours
    anchor = "reference procedure (Minigrid bot, 224px frames, blosc, pickle)"
    print(f"| {anchor} | {ref_s * 1e3:.2f} ms | {ref_b:,.0f} | {n_ref} |")
    print(f"| gen-dataset --workers 1 | {our_s * 1e6:.1f} µs | {our_b:,.0f} | {n_ours:,} |")
    print(f"| **ratio** | **{ref_s / our_s:,.0f}x faster** | **{ref_b / our_b:.0f}x smaller** | |")

    train, val = full
    full_flags = ["--preset", "babyai-small", "--episodes", str(train), "--val-episodes", str(val)]
    dt, size = ours(binary, scratch / "babyai-small", full_flags)
    n = train + val
    print(f"\n## BabyAISmall, {train:,} + {val:,} episodes, all {os.cpu_count()} cores\n")
    print(f"- gen-dataset: **{dt:.1f} s** wall ({n / dt:,.0f} episodes/s), **{size / 1e6:.0f} MB** on disk", end="")
    print(f" ({size / n:.0f} B/episode)")
    print(f"- the reference procedure at the rate above: {ref_s * n / 3600:.1f} CPU-hours, {ref_b * n / 1e9:.1f} GB")
    if args.out is None:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
