"""Behaviour cloning of a CBC policy on a generated dataset (thesis §3.3, spec §2.3-2.5).

Every episode is seen as its k states before success and their k actions (the post-success step is
dropped). What conditions the policy:

- ``reward`` (RCBC): the success reward times the one-hot task;
- ``goal`` (GCBC): CLIPT's visual embedding of [first frame ; final frame], computed once per
  episode through the frozen backbone (the reference trained GCBC on visual goals only);
- ``multimodal`` (GCBC^MM, thesis §4.3.2): a fair coin per batch picks the visual embedding or the
  textual one (CLIPT-1P: the backbone's text feature of the mission).

Checkpoints are self-contained (weights, the full config, CLIPT and its backbone, optimiser and RNG
state) so training resumes exactly and loading needs no network.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from nlgoals.checkpoint import read_checkpoint
from nlgoals.data import EpisodeDataset, collate
from nlgoals.models import CBCPolicy, PolicyConfig, rcbc_spec

CONDITIONINGS = ("reward", "goal", "multimodal")


@dataclass
class CBCTrainConfig:
    """One training run."""

    #: Dataset directory (``gen-dataset`` output).
    data: str
    #: Output directory (checkpoint, CSV log, config).
    out: str
    #: "reward" (RCBC), "goal" (GCBC on visual goals) or "multimodal" (GCBC on both).
    conditioning: str = "reward"
    #: The CLIPT checkpoint for "goal"/"multimodal" (2P for GCBC, 1P for the multimodal one).
    clipt: str | None = None
    #: Where backbone features of the dataset are cached (default: ``out/features``).
    feature_cache: str | None = None
    policy: PolicyConfig = field(default_factory=lambda: PolicyConfig(spec_dim=0, hidden_dim=2048))
    #: Frames are rendered at this tile size (8: 64x64 frames for 8x8 grids).
    tile_size: int = 8
    batch_size: int = 64
    epochs: int = 10
    #: Adam learning rate (the reference's RCBC default 5e-4; the thesis says GCBC's 5e-5).
    lr: float = 5e-4
    seed: int = 1
    #: Stop after this many optimiser steps (None: full epochs).
    max_steps: int | None = None
    num_workers: int = 0
    log_every: int = 50
    #: Cut each training episode into pieces of at most this many steps, at a random phase per
    #: episode, each piece starting from a zero GRU state: what the evaluation does when it resets
    #: the hidden state every ``reset_every`` steps. 0 trains on whole episodes (the thesis).
    train_chunk: int = 0
    #: "constant" (the thesis) or "cosine" decay to zero over the run.
    lr_schedule: str = "constant"
    #: TensorBoard event files in ``out/tb`` (beside the CSV log).
    tensorboard: bool = True
    #: "fp32", "bf16" (CPU autocast; about 2x faster at 96-128 px on CPUs with AVX512-BF16 or
    #: AMX) or "auto" (bf16 where the CPU has it).
    precision: str = "auto"


def lr_factor(schedule: str, total_steps: int):
    """The learning-rate multiplier per optimiser step: "constant" (the thesis) or "cosine"
    (half a cosine from 1 down to 0 over the run)."""
    if schedule == "constant":
        return lambda step: 1.0
    if schedule == "cosine":
        return lambda step: 0.5 * (1.0 + math.cos(math.pi * min(step, total_steps) / total_steps))
    raise ValueError(f"lr_schedule must be 'constant' or 'cosine', got {schedule!r}")


def distributed() -> tuple[int, int]:
    """(rank, world size): under ``torchrun`` (``WORLD_SIZE`` > 1) the gloo process group is
    started here (CPU), otherwise (0, 1)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        return 0, 1
    if not torch.distributed.is_initialized():
        torch.distributed.init_process_group("gloo")
    return torch.distributed.get_rank(), world


def use_bf16(precision: str) -> bool:
    """Whether ``precision`` means bf16 autocast on this machine."""
    if precision not in ("fp32", "bf16", "auto"):
        raise ValueError(f"precision must be 'fp32', 'bf16' or 'auto', got {precision!r}")
    if precision == "auto":
        return bool(getattr(torch.backends.mkldnn, "is_available", lambda: False)()) and bool(
            torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported()
        )
    return precision == "bf16"


def rcbc_batch(batch: dict, num_tasks: int) -> tuple[torch.Tensor, ...]:
    """RCBC's view of a batch (``convention='states'``): the k frames before success with their
    actions, and reward x one-hot task from the final kept step's reward."""
    lens = batch["length"]  # k actions -> k kept frames (the post-success state is dropped)
    frames = batch["frames"]  # uint8; the policy normalises the real (unpadded) frames
    proprio = batch["directions"].unsqueeze(-1)
    actions = batch["actions"]
    final_reward = batch["rewards"].gather(1, (lens - 1).unsqueeze(1)).squeeze(1)
    spec = rcbc_spec(final_reward, batch["task"], num_tasks)
    return frames, proprio, spec, lens, actions


def chunk_sequences(
    frames: torch.Tensor,
    proprio: torch.Tensor,
    spec: torch.Tensor,
    lens: torch.Tensor,
    actions: torch.Tensor,
    period: int,
    rng: np.random.Generator,
) -> tuple[torch.Tensor, ...]:
    """Cut every padded sequence into consecutive pieces of at most ``period`` steps (the first
    piece of each is 1..``period`` long, drawn from ``rng``), each returned as a sequence of its
    own with its episode's spec. Every real step is kept exactly once; padding stays padding."""
    piece_b, piece_start, piece_len = [], [], []
    for b, n in enumerate(lens.tolist()):
        start, end = 0, int(rng.integers(1, period + 1))
        while start < n:
            piece_b.append(b)
            piece_start.append(start)
            piece_len.append(min(end, n) - start)
            start, end = end, end + period
    rows = torch.tensor(piece_b)
    steps = (torch.tensor(piece_start).unsqueeze(1) + torch.arange(period)).clamp(max=frames.shape[1] - 1)
    cols = rows.unsqueeze(1)
    return frames[cols, steps], proprio[cols, steps], spec[rows], torch.tensor(piece_len), actions[cols, steps]


class GoalTable:
    """CLIPT goal embeddings of every episode, visual and textual, looked up by global id."""

    def __init__(self, clipt_path: str, data: str, cache_dir: str, progress: bool):
        from nlgoals.backbones import load_backbone
        from nlgoals.features import cached_features
        from nlgoals.train.clipt import load_clipt

        self.clipt, self.clipt_ckpt = load_clipt(clipt_path)
        #: The CLIPT weights' identity: a resumed run must use the same CLIPT.
        self.sha256 = hashlib.sha256(Path(clipt_path).read_bytes()).hexdigest()
        backbone = load_backbone(self.clipt_ckpt["backbone"])
        # The frame size CLIPT was trained at, so goals look as they will at evaluation.
        frame_size = self.clipt_ckpt["frame_size"]
        feats = cached_features(backbone, data, cache_dir, frame_size=frame_size, progress=progress)
        with torch.no_grad():
            start, end, text = (torch.from_numpy(a) for a in (feats.start, feats.end, feats.text))
            self.visual = self.clipt.visual(start, end)
            self.textual = self.clipt.textual(text, start)
        self.dim = self.visual.shape[1]

    def spec(self, ids: torch.Tensor, modality: str) -> torch.Tensor:
        """(B, dim) goal embeddings of the episodes ``ids``."""
        return (self.visual if modality == "visual" else self.textual)[ids]


def _config_to_dict(config: CBCTrainConfig) -> dict:
    return dataclasses.asdict(config)


def _config_from_dict(d: dict) -> CBCTrainConfig:
    d = dict(d)
    d["policy"] = PolicyConfig(**d["policy"])
    return CBCTrainConfig(**d)


def load_checkpoint(path: str | os.PathLike) -> tuple[CBCPolicy, CBCTrainConfig, dict]:
    """A trained policy, its config and the raw checkpoint (offline: everything is in the file,
    including, for GCBC, the CLIPT checkpoint under ``"clipt"`` with its backbone)."""
    ckpt = read_checkpoint(path, "policy checkpoint", "policy")
    config = _config_from_dict(ckpt["config"])
    policy = CBCPolicy(config.policy)
    policy.load_state_dict(ckpt["policy"])
    return policy, config, ckpt


def train_cbc(config: CBCTrainConfig, *, resume: bool = True, progress: bool = True) -> Path:
    """Train, writing ``out/checkpoint.pt`` after every epoch and ``out/log.csv`` (and TensorBoard
    events in ``out/tb``) as it goes; resumes from the checkpoint if there is one. Returns the
    checkpoint path. Under ``torchrun`` it trains data-parallel (DDP, gloo): every process reads
    its own share of each epoch and ``batch_size`` is per process; rank 0 writes the outputs."""
    if config.conditioning not in CONDITIONINGS:
        raise ValueError(f"conditioning must be one of {CONDITIONINGS}, got {config.conditioning!r}")
    if config.train_chunk < 0:
        raise ValueError(f"train_chunk must be 0 (whole episodes) or a positive step count, got {config.train_chunk}")
    if config.conditioning != "reward" and config.clipt is None:
        raise ValueError(f"conditioning {config.conditioning!r} needs a CLIPT checkpoint (clipt=...)")
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    dataset = EpisodeDataset(config.data, split="train", tile_size=config.tile_size, convention="states")
    tasks = list(dataset.native.tasks)
    goals = None
    if config.conditioning == "reward":
        spec_dim = len(tasks)
    else:
        goals = GoalTable(config.clipt, config.data, config.feature_cache or str(out / "features"), progress)
        spec_dim = goals.dim
    config = dataclasses.replace(config, policy=dataclasses.replace(config.policy, spec_dim=spec_dim))
    coin = np.random.default_rng(config.seed + 99)
    bf16 = use_bf16(config.precision)
    rank, world = distributed()
    torch.manual_seed(config.seed)
    policy = CBCPolicy(config.policy)
    optimiser = torch.optim.Adam([p for p in policy.parameters() if p.requires_grad], lr=config.lr)
    total_steps = config.epochs * (len(dataset) // max(world, 1) // config.batch_size)
    if config.max_steps is not None:
        total_steps = min(total_steps, config.max_steps)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimiser, lr_factor(config.lr_schedule, max(total_steps, 1)))
    ckpt_path = out / "checkpoint.pt"
    epoch, step = 0, 0
    if resume and ckpt_path.exists():
        _, saved_config, ckpt = load_checkpoint(ckpt_path)
        if _config_to_dict(saved_config) != _config_to_dict(config):
            raise ValueError(f"{ckpt_path} was trained with another configuration; use another out")
        if goals is not None and ckpt.get("clipt_sha256") != goals.sha256:
            raise ValueError(f"{ckpt_path} was trained with other CLIPT weights than {config.clipt}; use another out")
        policy.load_state_dict(ckpt["policy"])
        optimiser.load_state_dict(ckpt["optimiser"])
        if "scheduler" in ckpt:
            scheduler.load_state_dict(ckpt["scheduler"])
        elif config.lr_schedule != "constant":  # written before schedules existed: it was constant
            raise ValueError(f"{ckpt_path} has no learning-rate schedule state; use another out")
        epoch, step = ckpt["epoch"], ckpt["step"]
        torch.set_rng_state(ckpt["torch_rng"])
        coin = ckpt["coin_rng"]
    model = policy
    if world > 1:
        # Identical initial weights on every rank (same seed); DDP averages the gradients.
        model = torch.nn.parallel.DistributedDataParallel(policy)
    writer = None
    finished = epoch >= config.epochs or (config.max_steps is not None and step >= config.max_steps)
    if rank == 0:
        (out / "config.json").write_text(json.dumps(_config_to_dict(config), indent=2) + "\n")
        if config.tensorboard and not finished:
            from torch.utils.tensorboard import SummaryWriter

            writer = SummaryWriter(str(out / "tb"), purge_step=step or None)
    log_new = not (out / "log.csv").exists() or step == 0
    log_path = out / "log.csv" if rank == 0 else os.devnull
    with open(log_path, "w" if log_new else "a", newline="") as log_file:
        log = csv.writer(log_file)
        if log_new:
            log.writerow(["epoch", "step", "loss", "action_acc", "frames_per_s"])
        while epoch < config.epochs and (config.max_steps is None or step < config.max_steps):
            if world > 1:
                sampler = torch.utils.data.DistributedSampler(
                    dataset, num_replicas=world, rank=rank, shuffle=True, seed=config.seed, drop_last=True
                )
                sampler.set_epoch(epoch)
                order = {"sampler": sampler}
            else:
                order = {"shuffle": True, "generator": torch.Generator().manual_seed(config.seed * 1_000_003 + epoch)}
            loader = DataLoader(
                dataset,
                batch_size=config.batch_size,
                num_workers=config.num_workers,
                collate_fn=collate,
                drop_last=True,
                **order,
            )
            policy.train()
            bar = tqdm(loader, desc=f"epoch {epoch + 1}/{config.epochs}", disable=not progress, leave=False)
            losses, correct, total, frames_seen, t0 = [], 0, 0, 0, time.perf_counter()
            for batch in bar:
                frames, proprio, spec, lens, actions = rcbc_batch(batch, len(tasks))
                if goals is not None:
                    visual = config.conditioning == "goal" or coin.random() < 0.5
                    spec = goals.spec(batch["index"], "visual" if visual else "textual")
                if config.train_chunk > 0:
                    frames, proprio, spec, lens, actions = chunk_sequences(
                        frames, proprio, spec, lens, actions, config.train_chunk, coin
                    )
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    out_ = model(frames, proprio, spec, lens)
                out_ = out_.float() if isinstance(out_, torch.Tensor) else tuple(t.float() for t in out_)
                loss = policy.loss(out_, actions, lens)
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                optimiser.step()
                scheduler.step()
                step += 1
                losses.append(loss.item())
                with torch.no_grad():
                    target = torch.nn.utils.rnn.pack_padded_sequence(
                        actions, lens.cpu(), batch_first=True, enforce_sorted=False
                    ).data
                    correct += int((policy.actor.act(out_) == target).sum())
                    total += int(lens.sum())
                frames_seen += int(lens.sum())
                last = step == config.max_steps or len(losses) == len(loader)
                if step % config.log_every == 0 or last:
                    rate = frames_seen / (time.perf_counter() - t0)
                    log.writerow(
                        [epoch, step, float(np.mean(losses[-config.log_every :])), correct / max(total, 1), rate]
                    )
                    log_file.flush()
                    if writer is not None:
                        writer.add_scalar("train/loss", float(np.mean(losses[-config.log_every :])), step)
                        writer.add_scalar("train/action_acc", correct / max(total, 1), step)
                        writer.add_scalar("train/frames_per_s", rate, step)
                    bar.set_postfix(
                        loss=f"{np.mean(losses[-config.log_every :]):.3f}", acc=f"{correct / max(total, 1):.3f}"
                    )
                if config.max_steps is not None and step >= config.max_steps:
                    break
            epoch += 1
            if rank != 0:
                torch.distributed.barrier()
                continue
            tmp = ckpt_path.with_suffix(".tmp")
            torch.save(
                {
                    "config": _config_to_dict(config),
                    "policy": policy.state_dict(),
                    "optimiser": optimiser.state_dict(),
                    "scheduler": scheduler.state_dict(),
                    "epoch": epoch,
                    "step": step,
                    "epoch_loss": float(np.mean(losses)) if losses else None,
                    "torch_rng": torch.get_rng_state(),
                    "coin_rng": coin,
                    "tasks": tasks,
                    "clipt": goals.clipt_ckpt if goals is not None else None,
                    "clipt_sha256": goals.sha256 if goals is not None else None,
                    "world_size": world,
                },
                tmp,
            )
            tmp.replace(ckpt_path)  # never a half-written checkpoint
            if world > 1:
                torch.distributed.barrier()
    if writer is not None:
        writer.close()
    return ckpt_path


def add_arguments(p) -> None:
    """``nlgoals train-policy`` flags."""
    p.add_argument("--data", required=True, help="dataset directory (gen-dataset output)")
    p.add_argument("--conditioning", choices=CONDITIONINGS, default="reward", help="RCBC, GCBC or multimodal GCBC")
    p.add_argument("--clipt", default=None, help="CLIPT checkpoint (GCBC: 2P; multimodal: 1P)")
    p.add_argument("--feature-cache", default=None, help="backbone-feature cache directory (default OUT/features)")
    p.add_argument("--precision", choices=["auto", "bf16", "fp32"], default="auto")
    p.add_argument("--out", required=True, help="run directory (checkpoint.pt, log.csv, config.json)")
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--lr", type=float, default=5e-4)
    p.add_argument("--hidden", type=int, default=2048, help="GRU hidden size (thesis 2048)")
    p.add_argument("--tile-size", type=int, default=8, help="frame tile size (8: 64x64 frames)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--max-steps", type=int, default=None)
    p.add_argument("--num-workers", type=int, default=0, help="DataLoader workers")
    p.add_argument("--lr-schedule", choices=["constant", "cosine"], default="constant")
    p.add_argument(
        "--train-chunk",
        type=int,
        default=0,
        help="train on pieces of at most this many steps, each from a zero GRU state (0: whole episodes)",
    )
    p.set_defaults(run=_run)


def _run(args) -> int:
    config = CBCTrainConfig(
        data=args.data,
        out=args.out,
        conditioning=args.conditioning,
        clipt=args.clipt,
        feature_cache=args.feature_cache,
        precision=args.precision,
        policy=PolicyConfig(spec_dim=0, hidden_dim=args.hidden),
        tile_size=args.tile_size,
        batch_size=args.batch_size,
        epochs=args.epochs,
        lr=args.lr,
        seed=args.seed,
        max_steps=args.max_steps,
        num_workers=args.num_workers,
        lr_schedule=args.lr_schedule,
        train_chunk=args.train_chunk,
    )
    path = train_cbc(config)
    print(f"wrote {path}")
    return 0
