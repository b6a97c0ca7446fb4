"""Contrastive pre-training of the embedded backbone (``nlgoals pretrain-backbone``).

CLIP-style (symmetric InfoNCE, learnable temperature) on (goal frame, instruction) pairs: a
``babyai-play`` dataset's (final frame, mission) or, for a tabletop language dataset, its
windows' (last frame, instruction). The model itself is ``nlgoals.backbones.embedded``. With the
frozen pre-trained text side (``text="minilm"``) only the image tower and the temperature learn:
locked-text tuning.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional
from tqdm import tqdm

from nlgoals.augment import check_probability
from nlgoals.backbones.embedded import EmbeddedBackbone, EmbeddedConfig, with_text_side
from nlgoals.checkpoint import save_checkpoint
from nlgoals.data import EpisodeDataset, collate, world_of
from nlgoals.data.tabletop import PairBatches, goal_pairs
from nlgoals.models.clipt import contrastive_loss
from nlgoals.reproducibility import pinned_threads
from nlgoals.rewording import load_split


def clip_loss(image: torch.Tensor, text: torch.Tensor, logit_scale: torch.Tensor) -> torch.Tensor:
    """CLIP's symmetric InfoNCE with an exponentiated, capped temperature."""
    return contrastive_loss(image, text, logit_scale.clamp(max=float(np.log(100))).exp())


@dataclass
class PretrainHyperparams:
    """How the embedded backbone is pre-trained: its sizes, optimiser and data (what an
    experiment's ``backbone.pretrain`` holds; the dataset and output are ``PretrainConfig``'s)."""

    model: EmbeddedConfig = dataclasses.field(default_factory=EmbeddedConfig)
    batch_size: int = 256
    epochs: int = 3
    lr: float = 1e-3
    seed: int = 0
    #: Use only this many training episodes (None: all).
    max_episodes: int | None = None
    #: Mission strings or their paraphrases (``text="paraphrase"`` needs a ``--paraphrase`` dataset).
    text: str = "mission"
    #: Share of the training pairs held out to pick the epoch (0: train on all, keep the last epoch).
    #: The evaluation's windows are never used for this.
    holdout: float = 0.0
    #: With ``holdout``: stop after this many epochs without a lower held-out loss (None: run all
    #: ``epochs``); the weights of the best epoch are the ones saved.
    patience: int | None = None
    #: Paraphrase augmentation: the probability that a training pair's instruction is replaced by
    #: a training-side rewording of it (``nlgoals.rewording``), drawn per pair and epoch. An
    #: embedded text side only learns the substitutes' words this way. 0: the instructions as they are.
    augment: float = 0.0


@dataclass(kw_only=True)
class PretrainConfig(PretrainHyperparams):
    """``nlgoals pretrain-backbone``: contrastive pre-training of the embedded backbone."""

    #: A babyai-play dataset (``gen-dataset --preset babyai-play``).
    data: str
    #: Output file (``backbone.pt``); a CSV log is written beside it.
    out: str


def _pairs_loader(data: str, split: str, config: PretrainConfig, shuffle: bool, ids=None):
    from torch.utils.data import DataLoader, Subset

    ds = EpisodeDataset(data, split=split, frames="first_last", frame_size=config.model.image_size, text=config.text)
    if ids is not None:
        ds = Subset(ds, [int(i) for i in ids])
    gen = torch.Generator().manual_seed(config.seed)
    return DataLoader(
        ds, batch_size=config.batch_size, shuffle=shuffle, generator=gen, collate_fn=collate, drop_last=shuffle
    )


def _babyai_train(config: PretrainConfig):
    """(fit, held out or None) loaders of a babyai-play dataset's training split."""
    size = config.model.image_size
    n = len(EpisodeDataset(config.data, split="train", frames="first_last", frame_size=size, text=config.text))
    ids = np.arange(n if config.max_episodes is None else min(n, config.max_episodes))
    if not config.holdout:
        return _pairs_loader(config.data, "train", config, True, None if len(ids) == n else ids), None
    order = np.random.default_rng(config.seed).permutation(len(ids))
    k = round(len(ids) * config.holdout)
    held, fit = np.sort(ids[order[:k]]), np.sort(ids[order[k:]])
    fit_loader = _pairs_loader(config.data, "train", config, True, fit)
    return fit_loader, _pairs_loader(config.data, "train", config, False, held)


def _check_selection(config: PretrainConfig) -> None:
    if not 0.0 <= config.holdout < 1.0:
        raise ValueError(f"backbone pre-training holdout must be in [0, 1), got {config.holdout}")
    if config.patience is not None and (not config.holdout or config.patience < 1):
        raise ValueError(
            f"backbone pre-training patience {config.patience} needs holdout > 0 and a patience of at least 1"
        )


@torch.no_grad()
def mean_pair_loss(model: EmbeddedBackbone, loader) -> float:
    """Mean contrastive loss over a fixed-order source of pair batches (batches of one skipped)."""
    losses = [
        clip_loss(model.encode_images(b["frames"][:, -1]), model.encode_text(b["text"]), model.logit_scale).item()
        for b in loader
        if len(b["text"]) > 1
    ]
    if not losses:
        raise ValueError("the held-out pairs make no batch of two or more; raise backbone.pretrain.holdout")
    return float(np.mean(losses))


@torch.no_grad()
def retrieval_accuracy(model: EmbeddedBackbone, loader, max_batches: int = 8) -> float:
    """Share of goal frames whose own mission is the nearest text in a batch (ties: any equal
    mission counts, since many episodes share a mission)."""
    hits, total = 0, 0
    for k, batch in enumerate(loader):
        if k == max_batches:
            break
        img = functional.normalize(model.encode_images(batch["frames"][:, -1]), dim=-1)
        txt = functional.normalize(model.encode_text(batch["text"]), dim=-1)
        best = (img @ txt.T).argmax(dim=1)
        hits += sum(batch["text"][int(j)] == batch["text"][i] for i, j in enumerate(best))
        total += len(best)
    return hits / max(total, 1)


def pretrain_backbone(config: PretrainConfig, *, progress: bool = True, train=None, val=None) -> Path:
    """Train the embedded backbone on (final frame, mission) pairs; writes ``config.out``. It runs
    on one thread, so the weights are the same bits whatever the caller's thread count.

    ``train`` and ``val`` replace the BabyAI loaders of ``config.data``: re-iterable sources of
    batches ``{"frames": uint8 (B, K, 3, H, W) whose last frame is the goal, "text": [str]}``."""
    with pinned_threads(EmbeddedBackbone.threads):
        return _pretrain(config, progress, train, val)


def _pretrain(config: PretrainConfig, progress: bool, train, val) -> Path:
    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(config.seed)
    _check_selection(config)
    model = EmbeddedBackbone(config.model)
    held = None
    if train is None:
        train, held = _babyai_train(config)
    elif config.holdout:
        if not isinstance(train, PairBatches):
            raise ValueError("backbone pre-training holdout needs the training pairs as PairBatches")
        train, held = train.split(config.holdout, config.seed)
    if val is None:
        val = _pairs_loader(config.data, "val", config, False)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr)
    check_probability("backbone.pretrain.augment", config.augment)
    reword = None
    if config.augment:
        from nlgoals.backbones.embedded import world_of_words

        split = load_split(world_of_words(config.model.words))
        rng = np.random.default_rng(config.seed + 31)

        def reword(texts: list[str]) -> list[str]:
            use = rng.random(len(texts)) < config.augment
            return [split.reword(t, rng, "train") if u else t for t, u in zip(texts, use, strict=True)]

    log_path = out.with_suffix(".csv")
    best = {"loss": float("inf"), "epoch": None, "state": None}
    with open(log_path, "w", newline="") as f:
        log = csv.writer(f)
        log.writerow(["epoch", "step", "loss", "val_retrieval", "pairs_per_s", "holdout_loss"])
        step = 0
        for epoch in range(config.epochs):
            model.train()
            t0, seen, losses = time.perf_counter(), 0, []
            for batch in tqdm(train, desc=f"backbone epoch {epoch + 1}/{config.epochs}", disable=not progress):
                texts = reword(batch["text"]) if reword else batch["text"]
                loss = clip_loss(
                    model.encode_images(batch["frames"][:, -1]), model.encode_text(texts), model.logit_scale
                )
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                optimiser.step()
                losses.append(loss.item())
                seen += len(batch["text"])
                step += 1
            model.eval()
            acc = retrieval_accuracy(model, val)
            rate = seen / (time.perf_counter() - t0)
            held_loss = mean_pair_loss(model, held) if held is not None else float("nan")
            log.writerow([epoch, step, float(np.mean(losses)), acc, rate, held_loss])
            f.flush()
            if held is not None and held_loss < best["loss"]:
                best = {"loss": held_loss, "epoch": epoch, "state": copy.deepcopy(model.state_dict())}
            if config.patience is not None and best["epoch"] is not None and epoch - best["epoch"] >= config.patience:
                break
    if best["state"] is not None:
        model.load_state_dict(best["state"])
    ref = model.reference()
    ref["trained_on"] = {"data": str(config.data), "config": json.loads(json.dumps(dataclasses.asdict(config)))}
    if best["epoch"] is not None:
        ref["trained_on"]["selected_epoch"] = best["epoch"]
    save_checkpoint(ref, out)
    return out


def add_arguments(p) -> None:
    """``nlgoals pretrain-backbone`` flags."""
    p.add_argument("--data", required=True, help="a babyai-play or tabletop-lang dataset directory")
    p.add_argument("--out", required=True, help="output file, e.g. runs/backbone.pt (log: backbone.csv)")
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--emb-dim", type=int, default=128, help="embedding width u (minilm: its 384)")
    p.add_argument(
        "--text-side",
        choices=["embedded", "minilm"],
        default="embedded",
        help="text tower: trained here, or the frozen pre-trained all-MiniLM-L6-v2 (locked-text tuning)",
    )
    p.add_argument("--max-episodes", type=int, default=None, help="train on at most this many episodes")
    p.add_argument("--text", choices=["mission", "paraphrase"], default="mission")
    p.add_argument(
        "--holdout", type=float, default=0.0, help="share of training pairs held out to pick the epoch (0: none)"
    )
    p.add_argument("--patience", type=int, default=None, help="with --holdout: stop after this many worse epochs")
    p.add_argument("--augment", type=float, default=0.0, help="probability of a training-side rewording per pair")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=_run)


def _run(args) -> int:
    tabletop = world_of(args.data) == "tabletop"
    model = EmbeddedConfig(emb_dim=args.emb_dim, words="tabletop" if tabletop else "babyai")
    model = with_text_side(model, args.text_side)
    config = PretrainConfig(
        data=args.data,
        out=args.out,
        model=model,
        batch_size=args.batch_size,
        epochs=args.epochs,
        lr=args.lr,
        seed=args.seed,
        max_episodes=args.max_episodes,
        text=args.text,
        holdout=args.holdout,
        patience=args.patience,
        augment=args.augment,
    )
    loaders = {}
    if tabletop:  # (last frame, instruction) pairs of the language windows
        size = config.model.image_size
        loaders["train"] = PairBatches(*goal_pairs(args.data, "train", size), config.batch_size, seed=config.seed)
        loaders["val"] = PairBatches(*goal_pairs(args.data, "val", size), config.batch_size, seed=None)
    path = pretrain_backbone(config, **loaders)
    print(f"wrote {path}")
    return 0
