"""Step a world with random actions and write rendered frames as PNG.

Builds an 8x8 BabyAI-style room (walls, a locked door, keys, balls, boxes) with random object
placement from the given seed, takes random actions, and writes the first frame, the last frame and
a contact sheet of the rollout under ``--out``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from PIL import Image

import nlgoals_rs
from nlgoals_rs import COLOR_NAMES, COLOR_TO_IDX, OBJECT_TO_IDX, STATE_TO_IDX

ROOM = 8


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the demo's options."""
    p.add_argument("--seed", type=int, default=0, help="seed for the layout and the actions (default 0)")
    p.add_argument("--steps", type=int, default=64, help="random actions to take (default 64)")
    p.add_argument("--tile-size", type=int, default=28, help="pixels per cell; 28 gives 224x224 (default)")
    p.add_argument("--out", type=Path, default=Path("results/demo"), help="output folder (default results/demo)")
    p.set_defaults(run=run)


def demo_room(rng: nlgoals_rs.Rng) -> nlgoals_rs.GridEnv:
    """A walled room with a locked door in its east wall and four random objects."""
    enc = np.zeros((ROOM, ROOM, 3), np.uint8)
    enc[:, :, 0] = OBJECT_TO_IDX["empty"]
    wall = (OBJECT_TO_IDX["wall"], COLOR_TO_IDX["grey"], 0)
    enc[[0, -1], :] = wall
    enc[:, [0, -1]] = wall
    door_color = COLOR_TO_IDX[rng.rand_color()]
    enc[ROOM - 1, rng.integers(1, ROOM - 1)] = (OBJECT_TO_IDX["door"], door_color, STATE_TO_IDX["locked"])
    free = [(x, y) for x in range(1, ROOM - 1) for y in range(1, ROOM - 1)]
    cells = rng.rand_subset(free, 5)
    for kind, (x, y) in zip(["key", "ball", "box", "key"], cells[:4], strict=True):
        enc[x, y] = (OBJECT_TO_IDX[kind], COLOR_TO_IDX[rng.rand_elem(COLOR_NAMES)], 0)
    enc[cells[0]] = (OBJECT_TO_IDX["key"], door_color, 0)  # the door's own key
    return nlgoals_rs.GridEnv.from_encoding(
        enc, cells[4], rng.integers(0, 4), max_steps=4 * ROOM * ROOM, mission="open the locked door"
    )


def contact_sheet(frames: list[np.ndarray], cols: int = 8) -> np.ndarray:
    """Frames tiled row by row with a 4-pixel white gutter."""
    h, w, _ = frames[0].shape
    rows = -(-len(frames) // cols)
    sheet = np.full((rows * (h + 4) - 4, cols * (w + 4) - 4, 3), 255, np.uint8)
    for k, f in enumerate(frames):
        r, c = divmod(k, cols)
        sheet[r * (h + 4) : r * (h + 4) + h, c * (w + 4) : c * (w + 4) + w] = f
    return sheet


def run(args: argparse.Namespace) -> int:
    """Run the demo and write its PNGs."""
    if args.steps < 1:
        raise SystemExit(f"--steps must be >= 1, got {args.steps}")
    rng = nlgoals_rs.Rng(args.seed)
    env = demo_room(rng)
    args.out.mkdir(parents=True, exist_ok=True)
    frames = [env.render(args.tile_size)]
    total, t0 = 0.0, time.perf_counter()
    for _ in range(args.steps):
        _, reward, terminated, truncated, _ = env.step(rng.integers(0, 7))
        total += reward
        frames.append(env.render(args.tile_size))
        if terminated or truncated:
            break
    dt = time.perf_counter() - t0
    Image.fromarray(frames[0]).save(args.out / "first.png")
    Image.fromarray(frames[-1]).save(args.out / "last.png")
    step = max(1, len(frames) // 32)
    Image.fromarray(contact_sheet(frames[::step][:32])).save(args.out / "rollout.png")
    print(f"{env!r}: {len(frames) - 1} steps (step + render) in {dt * 1e3:.1f} ms, return {total:.3f}")
    print(f"wrote {args.out / 'first.png'}, {args.out / 'last.png'} and {args.out / 'rollout.png'}")
    return 0
