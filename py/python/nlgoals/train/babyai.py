"""Behaviour cloning of a CBC policy on BabyAI demonstrations (thesis §3.3, spec §2.3-2.5).

Every episode is seen as its k states before success and their k actions (the post-success step is
dropped). What conditions the policy:

- ``reward`` (RCBC): the success reward times the one-hot task;
- ``goal`` (GCBC): CLIPT's visual embedding of [first frame ; final frame], computed once per
  episode through the frozen backbone (the reference trained GCBC on visual goals only);
- ``multimodal`` (GCBC^MM, thesis §4.3.2): a fair coin per batch picks the visual embedding or the
  textual one (CLIPT-1P: the backbone's text feature of the mission).

Checkpoints are self-contained (their kind, weights, the full config, CLIPT and its backbone,
optimiser and RNG state) so training resumes exactly and loading needs no network. The loop's
shared parts (schedule, autocast, log, checkpoints) are ``nlgoals.train.loop``.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from nlgoals.augment import check_probability
from nlgoals.checkpoint import generator_state, restore_generator
from nlgoals.config import from_dict
from nlgoals.data import EpisodeDataset, cached_features, collate
from nlgoals.models import CBCPolicy, PolicyConfig, pack_targets, rcbc_spec
from nlgoals.models.registry import build_policy, load_policy
from nlgoals.train.loop import (
    LoopHyperparams,
    TrainingLog,
    autocast,
    finished,
    float_outputs,
    optimiser_step,
    resumable_checkpoint,
    save_run_checkpoint,
    scheduler,
    use_bf16,
)

#: Conditioning -> the kind its checkpoints are tagged with.
KINDS = {"reward": "rcbc-babyai", "goal": "gcbc-babyai", "multimodal": "gcbc-mm-babyai"}
CONDITIONINGS = tuple(KINDS)


@dataclass
class CBCHyperparams(LoopHyperparams):
    """How a CBC policy is trained: its network, frames, optimiser and schedule (what an
    experiment's ``train`` holds; the run's data, output and seed are ``CBCTrainConfig``'s)."""

    policy: PolicyConfig = field(default_factory=lambda: PolicyConfig(spec_dim=0, hidden_dim=2048))
    #: Frames are rendered at this tile size (8: 64x64 frames for 8x8 grids).
    tile_size: int = 8
    batch_size: int = 64
    #: Adam learning rate (the reference's RCBC default 5e-4; the thesis says GCBC's 5e-5).
    lr: float = 5e-4
    num_workers: int = 0
    #: Cut each training episode into pieces of at most this many steps, at a random phase per
    #: episode, each piece starting from a zero GRU state and (GCBC) with its goal recomputed from
    #: the piece's first frame: what the evaluation does when it resets the hidden state and
    #: refreshes the goal's context every ``reset_every`` steps. 0 trains on whole episodes.
    train_chunk: int = 0
    #: Validation episodes (from the dataset's val split) scored after every epoch with true,
    #: swapped and zero goals (``val.csv``); 0 skips validation.
    val_episodes: int = 2000
    #: Paraphrase augmentation of the textual goals GCBC^MM trains on: the probability that a
    #: textual batch's instruction is one of its training-side rewordings (``nlgoals.augment``).
    text_augment: float = 0.0


@dataclass(kw_only=True)
class CBCTrainConfig(CBCHyperparams):
    """One training run: the hyperparameters, and what it reads, conditions on and writes."""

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
    seed: int = 1


def distributed() -> tuple[int, int]:
    """(rank, world size): under ``torchrun`` (``WORLD_SIZE`` > 1) the gloo process group is
    started here (CPU), otherwise (0, 1)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        return 0, 1
    if not torch.distributed.is_initialized():
        torch.distributed.init_process_group("gloo")
    return torch.distributed.get_rank(), world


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
    own with its episode's spec. Every real step is kept exactly once; padding stays padding.
    Returns frames, proprio, spec, lengths, actions, then each piece's sequence row and first step."""
    piece_b, piece_start, piece_len = [], [], []
    for b, n in enumerate(lens.tolist()):
        start, end = 0, int(rng.integers(1, period + 1))
        while start < n:
            piece_b.append(b)
            piece_start.append(start)
            piece_len.append(min(end, n) - start)
            start, end = end, end + period
    rows, starts = torch.tensor(piece_b), torch.tensor(piece_start)
    steps = (starts.unsqueeze(1) + torch.arange(period)).clamp(max=frames.shape[1] - 1)
    cols = rows.unsqueeze(1)
    return (
        frames[cols, steps],
        proprio[cols, steps],
        spec[rows],
        torch.tensor(piece_len),
        actions[cols, steps],
        rows,
        starts,
    )


class GoalTable:
    """CLIPT goals of every episode, looked up by global id: visual (CLIPT of the trajectory's
    context frame and final frame) and textual (of its instruction, with the context frame in
    phase 2). The context is the episode's first frame unless another frame's backbone feature is
    given (a training piece's first frame, as the evaluation refreshes it)."""

    def __init__(self, clipt_path: str, data: str, cache_dir: str, progress: bool, augment: bool = False):
        from nlgoals.backbones import load_backbone
        from nlgoals.train.clipt import load_clipt

        self.clipt, self.clipt_ckpt = load_clipt(clipt_path)
        #: The CLIPT weights' identity: a resumed run must use the same CLIPT.
        self.sha256 = hashlib.sha256(Path(clipt_path).read_bytes()).hexdigest()
        self.backbone = load_backbone(self.clipt_ckpt["backbone"])
        # The frame size CLIPT was trained at, so goals look as they will at evaluation.
        self.frame_size = self.clipt_ckpt["frame_size"]
        feats = cached_features(self.backbone, data, cache_dir, frame_size=self.frame_size, progress=progress)
        self.start, self.end, self.text = (torch.from_numpy(a).float() for a in (feats.start, feats.end, feats.text))
        self.dim = self.clipt.visual_head[-1].out_features
        #: The instructions' training-side rewordings (``nlgoals.augment.TextBank``), with ``augment``.
        self.bank = None
        if augment:
            from nlgoals.augment import TextBank

            self.bank = TextBank.of_features(self.backbone, feats, "babyai", cache_dir)

    @torch.no_grad()
    def context(self, frames: torch.Tensor) -> torch.Tensor:
        """Backbone features of uint8 frames (N, 3, H, W), the goal's context."""
        return self.backbone.encode_images(frames)

    @torch.no_grad()
    def spec(
        self, ids: torch.Tensor, modality: str, context: torch.Tensor | None = None, text: torch.Tensor | None = None
    ) -> torch.Tensor:
        """(B, dim) goals of the episodes ``ids`` (global), each seen from its own first frame or
        from ``context`` (B, u) backbone features; textual goals of ``text`` (B, u) text features
        where given (a rewording), else of the episodes' instructions."""
        ids = torch.as_tensor(ids, dtype=torch.long)
        ctx = self.start[ids] if context is None else context
        if modality == "visual":
            return self.clipt.visual(ctx, self.end[ids])
        if modality == "textual":
            return self.clipt.textual(self.text[ids] if text is None else text, ctx)
        raise ValueError(f"modality must be 'visual' or 'textual', got {modality!r}")

    def mean_norm(self, ids, modality: str) -> float:
        """The goals' mean L2 norm over ``ids``: the scale a fair random-goal control uses."""
        return float(self.spec(torch.as_tensor(ids), modality).norm(dim=-1).mean())


#: The goals a validation pass scores each episode with: its own, another episode's (any task),
#: an episode's of another task, and none (all zeros).
GOAL_KINDS = ("true", "other_episode", "other_task", "zero")


class Validation:
    """Held-out goal-use check, run after every epoch: per-step action accuracy and NLL on the val
    split's first ``config.val_episodes`` episodes, with each of ``GOAL_KINDS``. The swaps are
    drawn once (seeded), so every epoch scores the same pairs. ``goal_gain`` = NLL with another
    episode's goal minus NLL with the true one (nats per step; 0: the goal is ignored), as on the
    tabletop. GCBC goals are seen from the scored sequence's own first frame, as in evaluation."""

    def __init__(self, config: CBCTrainConfig, num_tasks: int, goals: GoalTable | None):
        self.config, self.num_tasks, self.goals = config, num_tasks, goals
        self.dataset = EpisodeDataset(config.data, split="val", tile_size=config.tile_size, convention="states")
        n = min(len(self.dataset), config.val_episodes)
        rng = np.random.default_rng(config.seed + 7)
        self.n = n
        if n == 0:
            return
        episodes = [self.dataset.native[i] for i in range(n)]  # metadata only; frames come per batch
        self.task = torch.tensor([e["task"] for e in episodes], dtype=torch.long)
        self.reward = torch.tensor([float(e["rewards"][-1]) for e in episodes])
        # Global ids (what GoalTable is indexed by; an episode's own "index" counts within its split).
        self.index = torch.from_numpy(self.dataset.native.info()["id"][:n].astype(np.int64))
        # Another episode's: a random permutation with no fixed point (a cyclic shift of a shuffle).
        order = rng.permutation(n)
        other = np.empty(n, np.int64)
        other[order] = np.roll(order, 1)
        # Another task's: a uniformly drawn episode whose task differs (itself if there is none).
        task = self.task.numpy()
        other_task = np.arange(n)
        for t in np.unique(task):
            pool = np.flatnonzero(task != t)
            mine = np.flatnonzero(task == t)
            if len(pool):
                other_task[mine] = rng.choice(pool, size=len(mine))
        self.source = {"true": np.arange(n), "other_episode": other, "other_task": other_task}
        self.chunk_rng_seed = config.seed + 11
        # GCBC is scored with textual goals too, even when trained on visual ones only: that is how
        # it is instructed at evaluation.
        self.modalities = ["reward"] if config.conditioning == "reward" else ["visual", "textual"]

    def _spec(self, kind: str, rows: np.ndarray, modality: str, context: torch.Tensor | None) -> torch.Tensor:
        if kind == "zero":
            dim = self.num_tasks if modality == "reward" else self.goals.dim
            return torch.zeros(len(rows), dim)
        src = torch.from_numpy(self.source[kind][rows])
        if modality == "reward":
            return rcbc_spec(self.reward[src], self.task[src], self.num_tasks)
        return self.goals.spec(self.index[src], modality, context)

    @torch.no_grad()
    def run(self, policy: CBCPolicy, bf16: bool) -> dict:
        """``{modality: {kind: {"acc", "nll", "acc_first"}, "goal_gain": float}}`` (acc_first: the
        accuracy on each sequence's first action, where the goal decides the most)."""
        if self.n == 0:
            return {}
        was_training = policy.training
        policy.eval()
        chunk_rng = np.random.default_rng(self.chunk_rng_seed)
        sums: dict = {}
        for lo in range(0, self.n, 256):
            rows = np.arange(lo, min(lo + 256, self.n))
            batch = self.dataset.__getitems__(rows.tolist())
            frames, proprio, _, lens, actions = rcbc_batch(batch, self.num_tasks)
            piece_rows, starts = torch.arange(len(rows)), torch.zeros(len(rows), dtype=torch.long)
            if self.config.train_chunk > 0:
                frames, proprio, _, lens, actions, piece_rows, starts = chunk_sequences(
                    frames, proprio, torch.zeros(len(rows), 1), lens, actions, self.config.train_chunk, chunk_rng
                )
            context = None
            if self.goals is not None:
                context = self.goals.context(frames[:, 0])
            target = pack_targets(actions, lens)
            # The episode's first action (a piece's first step only where the piece starts the episode).
            at_start = (torch.arange(frames.shape[1]) == 0) & (starts == 0).unsqueeze(1)
            first = pack_targets(at_start, lens)
            for modality in self.modalities:
                for kind in GOAL_KINDS:
                    spec = self._spec(kind, rows[piece_rows.numpy()], modality, context)
                    with autocast("cpu", bf16):
                        logits = policy(frames, proprio, spec, lens)
                    logits = logits.float()
                    nll = torch.nn.functional.cross_entropy(logits, target.long(), reduction="none")
                    hit = (logits.argmax(-1) == target).float()
                    acc = sums.setdefault((modality, kind), [0.0, 0.0, 0.0, 0, 0])
                    acc[0] += float(hit.sum())
                    acc[1] += float(nll.sum())
                    acc[2] += float(hit[first].sum())
                    acc[3] += len(target)
                    acc[4] += int(first.sum())
        policy.train(was_training)
        out: dict = {}
        for (modality, kind), (hits, nll, hits_first, steps, firsts) in sums.items():
            out.setdefault(modality, {})[kind] = {
                "acc": hits / steps,
                "nll": nll / steps,
                "acc_first": hits_first / max(firsts, 1),
            }
        for kinds in out.values():
            kinds["goal_gain"] = kinds["other_episode"]["nll"] - kinds["true"]["nll"]
        return out


def validation_rows(epoch: int, step: int, result: dict) -> list[list]:
    """``val.csv`` rows of one validation pass."""
    rows = []
    for modality, kinds in result.items():
        for kind in GOAL_KINDS:
            m = kinds[kind]
            rows.append([epoch, step, modality, kind, m["acc"], m["nll"], m["acc_first"], kinds["goal_gain"]])
    return rows


def load_checkpoint(path: str | os.PathLike) -> tuple[CBCPolicy, CBCTrainConfig, dict]:
    """A trained BabyAI policy, its config and the raw checkpoint (offline: everything is in the
    file, including, for GCBC, the CLIPT checkpoint under ``"clipt"`` with its backbone)."""
    policy, ckpt = load_policy(path, tuple(KINDS.values()))
    return policy, from_dict(CBCTrainConfig, ckpt["config"]), ckpt


def train_cbc(config: CBCTrainConfig, *, resume: bool = True, progress: bool = True, on_step=None) -> Path:
    """Train, writing ``out/checkpoint.pt`` after every epoch and ``out/log.csv`` (and TensorBoard
    events in ``out/tb``) as it goes; resumes from the checkpoint if there is one. Returns the
    checkpoint path. Under ``torchrun`` it trains data-parallel (DDP, gloo): every process reads
    its own share of each epoch and ``batch_size`` is per process; rank 0 writes the outputs.
    ``on_step(policy, step)``, if given, is called after every optimiser step; training stops
    (the checkpoint written as at an epoch's end) when it returns True."""
    if config.conditioning not in CONDITIONINGS:
        raise ValueError(f"conditioning must be one of {CONDITIONINGS}, got {config.conditioning!r}")
    if config.train_chunk < 0:
        raise ValueError(f"train_chunk must be 0 (whole episodes) or a positive step count, got {config.train_chunk}")
    if config.conditioning != "reward" and config.clipt is None:
        raise ValueError(f"conditioning {config.conditioning!r} needs a CLIPT checkpoint (clipt=...)")
    check_probability("train.text_augment", config.text_augment)
    if config.text_augment and config.conditioning != "multimodal":
        raise ValueError(
            f"text_augment rewords the textual goals GCBC^MM trains on; {config.conditioning!r} trains on none"
        )
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    dataset = EpisodeDataset(config.data, split="train", tile_size=config.tile_size, convention="states")
    tasks = list(dataset.native.tasks)
    goals = None
    if config.conditioning == "reward":
        spec_dim = len(tasks)
    else:
        cache = config.feature_cache or str(out / "features")
        goals = GoalTable(config.clipt, config.data, cache, progress, augment=config.text_augment > 0)
        spec_dim = goals.dim
    # The tiles encoder's cells are the frames' tiles.
    policy_config = dataclasses.replace(config.policy, spec_dim=spec_dim, tile_pixels=config.tile_size)
    config = dataclasses.replace(config, policy=policy_config)
    coin = np.random.default_rng(config.seed + 99)
    # The trained goals' mean norm per modality, for random-goal controls at the trained scale.
    goal_norm = {}
    if goals is not None:
        train_ids = dataset.native.info()["id"]
        for modality in ("visual", "textual"):
            goal_norm[modality] = goals.mean_norm(train_ids, modality)
    bf16 = use_bf16(config.precision)
    rank, world = distributed()
    kind = KINDS[config.conditioning]
    torch.manual_seed(config.seed)
    policy = build_policy(config.policy)
    if config.policy.spec_center:
        if goals is None:
            raise ValueError("policy.spec_center centres CLIPT goals; RCBC's spec is a one-hot")
        # The mean of the goals it trains on (both modalities for GCBC^MM, alike by the coin).
        modalities = ("visual",) if config.conditioning == "goal" else ("visual", "textual")
        train_ids = torch.from_numpy(dataset.native.info()["id"].astype(np.int64))
        policy.spec_mean.copy_(torch.stack([goals.spec(train_ids, m).mean(0) for m in modalities]).mean(0))
    optimiser = torch.optim.Adam([p for p in policy.parameters() if p.requires_grad], lr=config.lr)
    total_steps = config.epochs * (len(dataset) // max(world, 1) // config.batch_size)
    if config.max_steps is not None:
        total_steps = min(total_steps, config.max_steps)
    schedule = scheduler(optimiser, config.lr_schedule, total_steps)
    ckpt_path = out / "checkpoint.pt"
    epoch, step = 0, 0
    history: list[dict] = []  # one validation result per epoch
    sha = goals.sha256 if goals is not None else None
    ckpt = resumable_checkpoint(ckpt_path, kind, config, "policy checkpoint", sha) if resume else None
    if ckpt is not None:
        policy.load_state_dict(ckpt["policy"])
        optimiser.load_state_dict(ckpt["optimiser"])
        schedule.load_state_dict(ckpt["scheduler"])
        epoch, step = ckpt["epoch"], ckpt["step"]
        history = ckpt.get("validation", [])
        torch.set_rng_state(ckpt["torch_rng"])
        coin = restore_generator(ckpt["coin_rng"])
    validation = Validation(config, len(tasks), goals) if rank == 0 and config.val_episodes > 0 else None
    if validation is not None and step == 0:
        (out / "val.csv").unlink(missing_ok=True)
    model = policy
    if world > 1:
        # Identical initial weights on every rank (same seed); DDP averages the gradients.
        model = torch.nn.parallel.DistributedDataParallel(policy)
    if rank == 0:
        (out / "config.json").write_text(json.dumps(dataclasses.asdict(config), indent=2) + "\n")
    header = ["epoch", "step", "loss", "action_acc", "frames_per_s"]
    tensorboard = config.tensorboard and not finished(config, epoch, step)
    stopped = False
    with TrainingLog(out, header, step=step, tensorboard=tensorboard, enabled=rank == 0) as log:
        while not stopped and not finished(config, epoch, step):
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
                text = None
                if goals is not None:
                    visual = config.conditioning == "goal" or coin.random() < 0.5
                    modality = "visual" if visual else "textual"
                    if not visual and goals.bank is not None:  # the batch's instructions, some reworded
                        text = goals.bank.draw(np.asarray(batch["index"]), config.text_augment, coin)
                    spec = goals.spec(batch["index"], modality, text=text)
                if config.train_chunk > 0:
                    frames, proprio, spec, lens, actions, rows, _ = chunk_sequences(
                        frames, proprio, spec, lens, actions, config.train_chunk, coin
                    )
                    if goals is not None:  # each piece's goal from its own first frame
                        piece_text = None if text is None else text[rows]
                        spec = goals.spec(batch["index"][rows], modality, goals.context(frames[:, 0]), piece_text)
                with autocast("cpu", bf16):
                    out_ = model(frames, proprio, spec, lens)
                out_ = float_outputs(out_)
                losses.append(optimiser_step(policy, optimiser, schedule, out_, actions, lens))
                step += 1
                with torch.no_grad():
                    target = torch.nn.utils.rnn.pack_padded_sequence(
                        actions, lens.cpu(), batch_first=True, enforce_sorted=False
                    ).data
                    correct += int((policy.act(out_) == target).sum())
                    total += int(lens.sum())
                frames_seen += int(lens.sum())
                last = step == config.max_steps or len(losses) == len(loader)
                if step % config.log_every == 0 or last:
                    rate = frames_seen / (time.perf_counter() - t0)
                    recent, acc = float(np.mean(losses[-config.log_every :])), correct / max(total, 1)
                    log.row([epoch, step, recent, acc, rate])
                    log.scalars("train", {"loss": recent, "action_acc": acc, "frames_per_s": rate}, step)
                    bar.set_postfix(
                        loss=f"{np.mean(losses[-config.log_every :]):.3f}", acc=f"{correct / max(total, 1):.3f}"
                    )
                if config.max_steps is not None and step >= config.max_steps:
                    break
                if on_step is not None and on_step(policy, step):
                    stopped = True
                    break
            epoch += 1
            if validation is not None and rank == 0:
                result = validation.run(policy, bf16)
                history.append({"epoch": epoch, "step": step, **result})
                with open(out / "val.csv", "a", newline="") as f:
                    w = csv.writer(f)
                    if f.tell() == 0:
                        w.writerow(["epoch", "step", "modality", "goal", "acc", "nll", "acc_first", "goal_gain"])
                    w.writerows(validation_rows(epoch, step, result))
                for modality, kinds in result.items():
                    log.scalars(f"val/{modality}", {"goal_gain": kinds["goal_gain"], "acc": kinds["true"]["acc"]}, step)
            if rank != 0:
                torch.distributed.barrier()
                continue
            save_run_checkpoint(
                ckpt_path,
                kind,
                config,
                policy=policy.state_dict(),
                optimiser=optimiser.state_dict(),
                scheduler=schedule.state_dict(),
                epoch=epoch,
                step=step,
                epoch_loss=float(np.mean(losses)) if losses else None,
                torch_rng=torch.get_rng_state(),
                coin_rng=generator_state(coin),
                tasks=tasks,
                clipt=goals.clipt_ckpt if goals is not None else None,
                clipt_sha256=sha,
                world_size=world,
                validation=history,
                goal_norm=goal_norm,
            )
            if world > 1:
                torch.distributed.barrier()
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
    p.add_argument("--val-episodes", type=int, default=2000, help="validation episodes per epoch (0: none)")
    p.add_argument("--encoder", choices=["thesis", "tiles"], default="thesis", help="perception network")
    p.add_argument("--film", action="store_true", help="condition the encoder's blocks on the spec (FiLM)")
    p.add_argument("--spec-sphere", action="store_true", help="goals on the sphere of radius sqrt(d)")
    p.add_argument("--text-augment", type=float, default=0.0, help="multimodal: probability of a reworded textual goal")
    p.set_defaults(run=_run)


def _run(args) -> int:
    config = CBCTrainConfig(
        data=args.data,
        out=args.out,
        conditioning=args.conditioning,
        clipt=args.clipt,
        feature_cache=args.feature_cache,
        precision=args.precision,
        policy=PolicyConfig(
            spec_dim=0, hidden_dim=args.hidden, encoder=args.encoder, film=args.film, spec_sphere=args.spec_sphere
        ),
        tile_size=args.tile_size,
        batch_size=args.batch_size,
        epochs=args.epochs,
        lr=args.lr,
        seed=args.seed,
        max_steps=args.max_steps,
        num_workers=args.num_workers,
        lr_schedule=args.lr_schedule,
        train_chunk=args.train_chunk,
        val_episodes=args.val_episodes,
        text_augment=args.text_augment,
    )
    path = train_cbc(config)
    print(f"wrote {path}")
    return 0
