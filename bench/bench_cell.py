"""What one GMG-sweep cell's training costs: the ``small`` preset's policy (tile encoder, FiLM, GRU
256, 7-step chunks) trained by ``train_cbc`` on a BabyAISmall dataset, in ms per step.

The anchor is the same training with the frames normalised before the encoder (one float copy of
every frame, as before the tile encoder read uint8 frames itself); ours folds the normalisation
into the encoder's first convolution. Both run in this process on the same data and seeds, at
1 and at 2 torch threads; the last lines say what two 1-thread workers (the sweep's default on a
2-core machine) give against one 2-thread process.

    python bench/bench_cell.py [--steps 60]
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import tempfile
import time
from pathlib import Path

import torch

import nlgoals.models.perception as perception
import nlgoals_rs
from nlgoals.config import extend
from nlgoals.experiments.gmg import load_experiment
from nlgoals.train.babyai import CBCTrainConfig, train_cbc


def ms_per_step(data: Path, out: Path, steps: int, threads: int, fold: bool) -> float:
    """Wall ms per training step (after a warm-up of 5 steps) of the small preset's RCBC."""
    perception.TileEncoder.reads_uint8 = fold
    torch.set_num_threads(threads)
    exp = load_experiment("small")
    t = exp.train
    policy = dataclasses.replace(t.policy, spec_dim=0, spec_sphere=False, spec_center=False)
    times: list[float] = []

    def on_step(_policy, step):
        times.append(time.perf_counter())
        return False

    run = out / f"run-{threads}-{fold}"
    cfg = extend(
        CBCTrainConfig,
        t,
        data=str(data),
        out=str(run),
        conditioning="reward",
        clipt=None,
        policy=policy,
        max_steps=steps + 5,
        val_episodes=0,
        seed=1,
    )
    train_cbc(cfg, resume=False, progress=False, on_step=on_step)
    perception.TileEncoder.reads_uint8 = True
    return 1000 * (times[-1] - times[4]) / (len(times) - 5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=60)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "cc"
        argv = ["--preset", "babyai-small", "--episodes", str(64 * (args.steps + 10)), "--val-episodes", "100"]
        nlgoals_rs.gen_dataset_main([*argv, "--out", str(data), "--quiet"])
        print(f"# {platform.machine()}, torch {torch.__version__}, {args.steps} steps of 64 episodes")
        print("| threads | frames normalised first (ms/step) | normalised in the first conv (ms/step) | ratio |")
        print("|---|---|---|---|")
        ours = {}
        for threads in (1, 2):
            anchor = ms_per_step(data, Path(tmp), args.steps, threads, fold=False)
            ours[threads] = ms_per_step(data, Path(tmp), args.steps, threads, fold=True)
            print(f"| {threads} | {anchor:.1f} | {ours[threads]:.1f} | {anchor / ours[threads]:.2f}x |")
        # Two 1-thread workers train two cells in the time one takes; one 2-thread process, one.
        print(f"two 1-thread workers vs one 2-thread process: {2 * ours[2] / ours[1]:.2f}x the cells per hour")


if __name__ == "__main__":
    main()
