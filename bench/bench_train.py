"""Policy-training throughput (frames/s): the reference's way against ours, same model, one run.

Both train the thesis' CBC network (Fig 3.2 CNN, GRU, discrete actor) on real batches of a
BabyAISmall dataset with Adam. *Reference* (spec §2.3, §3.5): frames normalised on the whole padded
batch, the CNN run on every padded frame (only the GRU input is packed), fp32. *Ours*: the
policy normalises and encodes only the real frames, then bf16 CPU autocast where the CPU has it
(``precision="auto"``). Frames/s count real frames (what a step learns from); the loader is
included in both.

    python bench/bench_train.py [--quick]
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time

import torch
from torch.nn.utils.rnn import pack_padded_sequence

import nlgoals_rs
from nlgoals.data import EpisodeDataset
from nlgoals.frames import normalise
from nlgoals.models import CBCPolicy, PolicyConfig
from nlgoals.train.babyai import rcbc_batch
from nlgoals.train.loop import use_bf16

BATCH = 64


def reference_forward(policy: CBCPolicy, frames, proprio, spec, lens):
    """The reference's forward: CNN over all B x S frames (padding too), then a packed GRU."""
    b, s = frames.shape[:2]
    x = normalise(frames)  # the whole padded batch, as the reference's per-frame transforms do
    v = policy.vision(x.reshape(b * s, *x.shape[2:])).reshape(b, s, -1)
    spec = spec.unsqueeze(1).expand(b, s, spec.shape[-1])
    inputs = torch.cat([spec, v, policy.proprio(proprio)], dim=-1)
    packed = pack_padded_sequence(inputs, lens.cpu(), batch_first=True, enforce_sorted=False)
    out, _ = policy.gru(packed)
    return policy.actor(out.data)


def rate(data: str, tile: int, hidden: int, mode: str, steps: int) -> float:
    torch.manual_seed(0)
    ds = EpisodeDataset(data, split="train", tile_size=tile, convention="states")
    policy = CBCPolicy(PolicyConfig(spec_dim=6, hidden_dim=hidden))
    opt = torch.optim.Adam(policy.parameters(), lr=5e-4)
    bf16 = mode == "ours" and use_bf16("auto")
    g = torch.Generator().manual_seed(0)
    frames_seen, t0 = 0, None
    for k in range(steps + 2):
        if k == 2:  # two warm-up steps
            frames_seen, t0 = 0, time.perf_counter()
        idx = torch.randint(0, len(ds), (BATCH,), generator=g).tolist()
        frames, proprio, spec, lens, actions = rcbc_batch(ds.__getitems__(idx), 6)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out = (
                policy(frames, proprio, spec, lens)
                if mode == "ours"
                else reference_forward(policy, frames, proprio, spec, lens)
            )
        loss = policy.loss(out.float(), actions, lens)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        frames_seen += int(lens.sum())
    return frames_seen / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    steps = 3 if args.quick else 20
    configs = [(8, 256), (12, 256)] if args.quick else [(8, 256), (12, 256), (16, 256), (28, 256), (12, 2048)]
    with tempfile.TemporaryDirectory() as d:
        nlgoals_rs.gen_dataset_main(
            ["--preset", "babyai-small", "--episodes", "4000", "--val-episodes", "100", "--out", d, "--quiet"]
        )
        print(
            f"# CBC training throughput, {platform.processor() or platform.machine()}, "
            f"torch {torch.__version__}, {torch.get_num_threads()} threads, bf16 autocast: {use_bf16('auto')}"
        )
        print("| frames | GRU | reference (frames/s) | ours (frames/s) | ratio |")
        print("|---|---|---|---|---|")
        for tile, hidden in configs:
            ref = rate(d, tile, hidden, "reference", steps)
            ours = rate(d, tile, hidden, "ours", steps)
            print(f"| {8 * tile}x{8 * tile} | {hidden} | {ref:.0f} | {ours:.0f} | {ours / ref:.1f}x |", flush=True)


if __name__ == "__main__":
    main()
