"""Gridworld throughput, nlgoals_rs against Minigrid, measured in the same run on one core.

Workloads (the same worlds in both): env step with observation encoding, full RGB frame 224x224
(8x8 room at tile 28), agent-view encoding (`gen_obs`). For ours, both the per-call Python API and
the batched calls (`step_many`, `render_many`), which cross the Python boundary once per batch.

    python bench/bench_gridworld.py            # full run
    python bench/bench_gridworld.py --quick    # a few seconds, for CI
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from layouts import Layout, make_minigrid, make_ours


def bench_world(side: int) -> Layout:
    """A walled room of `side` cells with a fixed scatter of keys, balls and boxes."""
    rng = np.random.default_rng(side)
    objects = {}
    for x in range(side):
        for y in range(side):
            if x in (0, side - 1) or y in (0, side - 1):
                objects[(x, y)] = ("wall", "grey", 0, None)
    kinds = ["key", "ball", "box"]
    colors = ["red", "green", "blue", "purple", "yellow", "grey"]
    for _ in range(side * side // 10):
        x, y = (int(v) for v in rng.integers(1, side - 1, size=2))
        if (x, y) != (1, 1):
            objects[(x, y)] = (kinds[rng.integers(3)], colors[rng.integers(6)], 0, None)
    return Layout(side, side, objects, (1, 1), 0, max_steps=10**9)


def rate(fn, n: int, min_time: float) -> float:
    """Calls of `fn` per second: repeat batches of `n` until `min_time` has passed."""
    fn()  # warm caches
    count, t0 = 0, time.perf_counter()
    while True:
        for _ in range(n):
            fn()
        count += n
        dt = time.perf_counter() - t0
        if dt >= min_time:
            return count / dt


def batched_rate(fn, items_per_call: int, min_time: float) -> float:
    fn()
    count, t0 = 0, time.perf_counter()
    while True:
        fn()
        count += items_per_call
        dt = time.perf_counter() - t0
        if dt >= min_time:
            return count / dt


def step_rates(side: int, actions: np.ndarray, t_min: float) -> tuple[float, float, float]:
    """Steps with observation per second: Minigrid, ours per call, ours batched (`step_many`)."""
    layout = bench_world(side)
    mg, ours = make_minigrid(layout), make_ours(layout)
    acts = [int(a) for a in np.resize(actions, 10**6)]
    k = iter(range(10**9))

    def mg_step():
        mg.step(acts[next(k) % len(acts)])

    def our_step():
        ours.step(acts[next(k) % len(acts)])

    buf = np.zeros((len(actions), 7, 7, 3), np.uint8)
    return (
        rate(mg_step, 200, t_min),
        rate(our_step, 2000, t_min),
        batched_rate(lambda: ours.step_many(actions, buf), len(actions), t_min),
    )


def render_rates(actions: np.ndarray, t_min: float, step_first: bool) -> tuple[float, float, float]:
    """Full 224x224 frames per second (optionally each after one step, so the scene changes)."""
    layout = bench_world(8)
    mg, ours = make_minigrid(layout), make_ours(layout)
    acts = [int(a) for a in np.resize(actions, 10**6)]
    k = iter(range(10**9))

    def mg_frame():
        if step_first:
            mg.step(acts[next(k) % len(acts)])
        mg.get_frame(True, 28)

    def our_frame():
        if step_first:
            ours.step(acts[next(k) % len(acts)])
        ours.render(28, True)

    frames = np.zeros((16, 224, 224, 3), np.uint8)
    batch = None if step_first else batched_rate(lambda: ours.render_many(frames, 28, True), len(frames), t_min)
    return rate(mg_frame, 20, t_min), rate(our_frame, 500, t_min), batch


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="short measurement windows (CI)")
    p.add_argument("--markdown", type=Path, help="also write the table as markdown to this file")
    args = p.parse_args()
    t_min = 0.3 if args.quick else 3.0
    actions = np.random.default_rng(0).integers(0, 6, size=4096)  # the six world-changing actions

    rows = []
    for side in (8, 22):
        rows.append((f"step + obs encoding, {side}x{side}", *step_rates(side, actions, t_min)))
    rows.append(("full RGB render 224x224 (tile 28)", *render_rates(actions, t_min, step_first=False)))
    rows.append(("step + full render 224x224", *render_rates(actions, t_min, step_first=True)))
    layout = bench_world(8)
    mg, ours = make_minigrid(layout), make_ours(layout)
    rows.append(
        ("agent-view encode (gen_obs)", rate(mg.gen_obs, 200, t_min), rate(ours.observation, 2000, t_min), None)
    )

    head = f"{'workload':38} {'Minigrid/s':>12} {'ours/s (call)':>14} {'ratio':>8} {'ours/s (batch)':>15} {'ratio':>8}"
    lines = [head, "-" * len(head)]
    md = [
        "| workload | Minigrid /s | ours /s (per call) | ratio | ours /s (batched) | ratio |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, m, o, b in rows:
        bs = f"{b:15,.0f} {b / m:7,.0f}x" if b else f"{'-':>15} {'-':>8}"
        lines.append(f"{name:38} {m:12,.0f} {o:14,.0f} {o / m:7,.0f}x {bs}")
        bmd = f"{b:,.0f} | {b / m:,.0f}x" if b else "- | -"
        md.append(f"| {name} | {m:,.0f} | {o:,.0f} | {o / m:,.0f}x | {bmd} |")
    cpu = platform.processor() or platform.machine()
    print(f"one core each; {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, quick={args.quick}")
    print("\n".join(lines))
    if args.markdown:
        args.markdown.write_text("\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
