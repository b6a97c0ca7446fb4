"""BabyAI level generation and vectorised stepping, nlgoals_rs against Minigrid in one run.

* reset (generation) rate on one core: Minigrid's `env.reset()` vs ours (`GridEnv.reset()`, one
  Python call per episode), for GoToLocal, PutNextLocal, GoTo and BossLevel;
* vectorised steps/s with observations into numpy: gymnasium's `SyncVectorEnv` over Minigrid vs our
  `VecEnv` (Rust, rayon across the machine's cores), 16 envs, random actions, auto-reset included.

    python bench/bench_babyai.py [--quick]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import time

import gymnasium as gym
import minigrid  # noqa: F401
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import nlgoals_rs

LEVELS = ["BabyAI-GoToLocal-v0", "BabyAI-PutNextLocal-v0", "BabyAI-GoTo-v0", "BabyAI-BossLevel-v0"]


def timed(fn, min_time: float) -> float:
    """Calls of `fn` per second over at least `min_time` seconds."""
    fn()
    n, t0 = 0, time.perf_counter()
    while (dt := time.perf_counter() - t0) < min_time:
        fn()
        n += 1
    return n / dt


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="short measurement windows (CI)")
    args = p.parse_args()
    t_min = 0.5 if args.quick else 4.0
    rows = []
    for level in LEVELS:
        mg = gym.make(level).unwrapped
        with contextlib.redirect_stdout(io.StringIO()):
            mg.reset(seed=0)
        ours = nlgoals_rs.make(level, seed=0)
        sink = io.StringIO()

        def mg_reset(env=mg, sink=sink):
            with contextlib.redirect_stdout(sink):  # rejection messages
                env.reset()

        rows.append((f"reset {level.split('-')[1]}", timed(mg_reset, t_min), timed(ours.reset, t_min)))

    n = 16
    for level in ["BabyAI-GoToLocal-v0", "BabyAI-BossLevel-v0"]:
        ref = SyncVectorEnv([lambda lv=level: gym.make(lv)] * n, autoreset_mode=AutoresetMode.SAME_STEP)
        with contextlib.redirect_stdout(io.StringIO()):
            ref.reset(seed=0)
        vec = nlgoals_rs.VecEnv(level, n, seed=0)
        rng = np.random.default_rng(0)
        acts = rng.integers(0, 7, size=(1024, n))
        k = iter(range(10**9))

        def ref_step(ref=ref, acts=acts, k=k):
            with contextlib.redirect_stdout(io.StringIO()):
                ref.step(acts[next(k) % 1024])

        def our_step(vec=vec, acts=acts, k=k):
            vec.step(acts[next(k) % 1024])

        rows.append((f"VecEnv x{n} step {level.split('-')[1]}", n * timed(ref_step, t_min), n * timed(our_step, t_min)))

    # Many envs: rayon spreads them over the cores (SyncVectorEnv's per-env rate does not grow).
    for level in ["BabyAI-GoToLocal-v0", "BabyAI-BossLevel-v0"]:
        big = 1024
        vec = nlgoals_rs.VecEnv(level, big, seed=0)
        acts = np.random.default_rng(0).integers(0, 7, size=(64, big))
        k = iter(range(10**9))
        ref_rate = next(m for name, m, _ in rows if name == f"VecEnv x{n} step {level.split('-')[1]}")

        def big_step(vec=vec, acts=acts, k=k):
            vec.step(acts[next(k) % 64])

        rows.append((f"VecEnv x{big} step {level.split('-')[1]}", ref_rate, big * timed(big_step, t_min)))

    print(f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, quick={args.quick}")
    print("resets: one core each; VecEnv: SyncVectorEnv x16 (one core) vs ours (rayon, all cores);")
    print("the x1024 rows compare against the x16 SyncVectorEnv rate (its per-env rate is flat in N)")
    head = f"{'workload':34} {'Minigrid/s':>12} {'ours/s':>12} {'ratio':>8}"
    print(head + "\n" + "-" * len(head))
    for name, m, o in rows:
        print(f"{name:34} {m:12,.0f} {o:12,.0f} {o / m:7,.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
