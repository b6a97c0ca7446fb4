"""BabyAI bot demonstrations per second: Minigrid's `BabyAIBot` against ours, in one run.

A demonstration is one episode: `reset(seed)`, then the bot picks every action until the episode
ends (env steps included on both sides). Rows:

* Minigrid: `BabyAIBot(env)` + `replan()`/`step()` in Python, one core;
* ours, per call: `env.reset(seed); env.solve()` from Python, one core;
* ours, batched: `nlgoals_rs.solve_seeds(level, seeds)` with rayon on 1 thread and on all cores
  (each in a subprocess, since rayon's pool size is fixed per process).

    python bench/bench_bot.py [--quick]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import subprocess
import sys
import time

import gymnasium as gym
import minigrid  # noqa: F401
from minigrid.utils.baby_ai_bot import BabyAIBot

import nlgoals_rs

LEVELS = ["BabyAI-GoToLocal-v0", "BabyAI-PutNextLocal-v0", "BabyAI-BossLevel-v0"]


def minigrid_rate(level: str, t_min: float) -> float:
    env = gym.make(level).unwrapped
    n, t0, seed = 0, time.perf_counter(), 0
    while time.perf_counter() - t0 < t_min:
        with contextlib.redirect_stdout(io.StringIO()):
            env.reset(seed=seed)
        bot = BabyAIBot(env)
        while True:
            _, _, te, tr, _ = env.step(bot.replan())
            if te or tr:
                break
        n, seed = n + 1, seed + 1
    return n / (time.perf_counter() - t0)


def ours_per_call_rate(level: str, t_min: float) -> float:
    env = nlgoals_rs.make(level, seed=0)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < t_min:
        env.reset(seed=n)
        env.solve()
        n += 1
    return n / (time.perf_counter() - t0)


def batched_rate(level: str, episodes: int, threads: int) -> float:
    """Demos/s of `solve_seeds` with `threads` rayon threads, measured in a fresh process."""
    code = (
        "import sys, time, nlgoals_rs\n"
        "level, n = sys.argv[1], int(sys.argv[2])\n"
        "nlgoals_rs.solve_seeds(level, list(range(n, n + 64)))\n"
        "t = time.perf_counter(); nlgoals_rs.solve_seeds(level, list(range(n)))\n"
        "print(n / (time.perf_counter() - t))\n"
    )
    env = {**os.environ, "RAYON_NUM_THREADS": str(threads)}
    out = subprocess.run([sys.executable, "-c", code, level, str(episodes)], env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr)
    return float(out.stdout)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="short measurement windows (CI)")
    args = p.parse_args()
    t_min = 1.0 if args.quick else 8.0
    cores = os.cpu_count() or 1
    rows = []
    for level in LEVELS:
        mg = minigrid_rate(level, t_min)
        per_call = ours_per_call_rate(level, t_min / 2)
        # Enough episodes for about t_min seconds on one thread.
        episodes = max(64, int(per_call * t_min / 2))
        one = batched_rate(level, episodes, 1)
        all_cores = batched_rate(level, episodes * cores, cores)
        rows.append((level.split("-")[1], mg, per_call, one, all_cores))
    print(f"{platform.machine()}, {cores} cores, Python {platform.python_version()}, quick={args.quick}")
    print("demonstrations/s (reset + bot-driven episode); ratios against Minigrid's bot on one core")
    head = (
        f"{'level':14} {'Minigrid':>9} {'ours/call':>10} {'ratio':>7} {'ours x1':>10} {'ratio':>7}"
        f" {f'ours x{cores}':>10} {'ratio':>7}"
    )
    print(head + "\n" + "-" * len(head))
    for name, mg, per_call, one, all_cores in rows:
        print(
            f"{name:14} {mg:9,.1f} {per_call:10,.0f} {per_call / mg:6,.0f}x {one:10,.0f} {one / mg:6,.0f}x"
            f" {all_cores:10,.0f} {all_cores / mg:6,.0f}x"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
