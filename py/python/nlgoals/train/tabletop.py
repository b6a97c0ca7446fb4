"""GCBC on tabletop play data (thesis §4.1.3, spec §2.6-2.8, §4.1-4.2): the DLML actor over the
7-D relative actions, trained on visual goals (the thesis) and, with ``text_goals`` > 0, also on
language windows conditioned on their instruction.

A sample is a window of ``window_min..window_max`` consecutive play states (CALVIN: 16-32) with
their static-camera frames, 8-D proprio and relative actions; its goal is CLIPT's visual embedding
of the window's [first frame ; last frame] through the frozen backbone. With ``text_goals`` = f, a
share f of every batch is instead windows of the language dataset's training episodes (expert
solutions of one task each), whose goal is CLIPT's textual embedding of [the window's first frame ;
the episode's instruction]: what the evaluation's textual goals are, so the policy learns from the
goals it will be given. Backbone features of every frame are computed once, so a goal costs one
small MLP call.

Checkpoints are self-contained (their kind, policy, config, CLIPT and its backbone, the proprio
statistics, optimiser and RNG state): training resumes exactly and evaluation needs nothing else.
The loop's shared parts (schedule, autocast, log, checkpoints) are ``nlgoals.train.loop``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional
from tqdm import tqdm

from nlgoals.atomic import write_atomically
from nlgoals.augment import check_probability
from nlgoals.checkpoint import generator_state, restore_generator
from nlgoals.config import from_dict
from nlgoals.data.tabletop import (
    PROPRIO_INDICES,
    PlayArrays,
    ProprioNormaliser,
    frame_features,
    load_play,
    play_windows,
    window_rows,
)
from nlgoals.features import backbone_digest
from nlgoals.models import CBCPolicy, PolicyConfig
from nlgoals.models.policy import pack_targets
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

#: The kind its checkpoints are tagged with.
KIND = "gcbc-tabletop"


def tabletop_policy_config(hidden_dim: int = 2048) -> PolicyConfig:
    """The thesis' CALVIN policy: 8-D proprio, DLML over 7 dims with K = 10 (256 bins in [-1, 1]);
    goals on the sphere (``PolicyConfig.spec_sphere``), so visual, textual and random goals share a scale."""
    return PolicyConfig(
        spec_dim=0,
        hidden_dim=hidden_dim,
        proprio=len(PROPRIO_INDICES),
        actor="dlml",
        num_actions=7,
        num_mixtures=10,
        spec_sphere=True,
    )


@dataclass
class TabletopGCBCHyperparams(LoopHyperparams):
    """How the tabletop GCBC is trained: its network, frames, windows, optimiser and schedule (what
    an experiment's ``train`` holds; the run's data, CLIPT, output and seed are ``TabletopGCBCConfig``'s)."""

    policy: PolicyConfig = field(default_factory=tabletop_policy_config)
    #: Frames the policy sees are resized to this (the thesis: 224; CLIP's processor).
    frame_size: int = 224
    window_min: int = 16
    window_max: int = 32
    #: A window starts every ``window_stride`` states of every episode per epoch (CALVIN: 1).
    window_stride: int = 1
    batch_size: int = 16
    lr: float = 5e-5
    #: Gaussian noise on the normalised proprio during training (CALVIN: 0.01).
    proprio_noise: float = 0.01
    #: Share of each batch drawn from the language dataset's training windows and conditioned on
    #: their instruction through CLIPT's textual head (0: visual goals only, as the thesis' GCBC).
    text_goals: float = 0.0
    #: Paraphrase augmentation of those textual goals: the probability that a language window's
    #: instruction is one of its training-side rewordings (``nlgoals.augment``).
    text_augment: float = 0.0
    #: Validation windows (from the val split) scored after every epoch.
    val_windows: int = 256
    #: Hold the decoded frames in memory (fast; ~N x S x S x 3 bytes) or read windows from the
    #: shards as they are drawn (CALVIN-sized play at 224 px).
    frames_in_memory: bool = True
    #: "auto" (CUDA when available), "cpu" or "cuda".
    device: str = "auto"


@dataclass(kw_only=True)
class TabletopGCBCConfig(TabletopGCBCHyperparams):
    """One GCBC run on tabletop play data: the hyperparameters, and what it reads and writes."""

    #: Play dataset directory (``gen-dataset --preset tabletop-play`` with ``rgb_static``), or a
    #: CALVIN directory (``training/`` and ``validation/``; ``nlgoals.data.calvin``).
    data: str
    #: The CLIPT checkpoint whose visual head makes the goals (the thesis: CLIPT-2P).
    clipt: str
    #: Output directory (checkpoint, CSV log, config, TensorBoard events).
    out: str
    seed: int = 1
    #: Cache for decoded frames and backbone features (default ``out/cache``).
    cache: str | None = None
    #: The language dataset (``gen-dataset --preset tabletop-lang``) whose training windows carry
    #: the textual goals (needed when ``text_goals`` > 0).
    lang_data: str | None = None


def resolve_device(name: str) -> torch.device:
    """``"auto"`` is CUDA when available, else the CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name not in ("cpu", "cuda") and not name.startswith("cuda:"):
        raise ValueError(f"device must be 'auto', 'cpu' or 'cuda[:N]', got {name!r}")
    return torch.device(name)


def load_tabletop_policy(path: str | os.PathLike) -> tuple[CBCPolicy, TabletopGCBCConfig, dict]:
    """A trained tabletop policy, its config and the raw checkpoint (CLIPT, backbone and proprio
    statistics inside)."""
    policy, ckpt = load_policy(path, (KIND,), "tabletop policy checkpoint")
    policy.eval()
    return policy, from_dict(TabletopGCBCConfig, ckpt["config"]), ckpt


class Goals:
    """CLIPT goals of windows from per-frame backbone features: visual ones of play windows, textual
    ones of language windows (``arrays["lang"]``, whose instructions are ``texts``)."""

    def __init__(
        self,
        clipt_path: str,
        arrays: dict[str, PlayArrays],
        cache: Path,
        progress: bool,
        device,
        texts: list[str] | None = None,
        augment: bool = False,
    ):
        from nlgoals.backbones import load_backbone
        from nlgoals.train.clipt import load_clipt

        self.clipt, self.clipt_ckpt = load_clipt(clipt_path)
        self.sha256 = hashlib.sha256(Path(clipt_path).read_bytes()).hexdigest()
        backbone = load_backbone(self.clipt_ckpt["backbone"]).to(device)
        self.frame_size = int(self.clipt_ckpt["frame_size"])
        digest = backbone_digest(backbone)
        self.features = {}
        for split, a in arrays.items():
            path = cache / f"play-features-{split}-{digest}-{self.frame_size}-{len(a.proprio)}.npy"
            if path.exists():
                self.features[split] = torch.from_numpy(np.load(path))
                continue
            f = frame_features(backbone, a.frames[self.frame_size], progress=progress)
            write_atomically(path, lambda tmp, f=f: np.save(tmp, f))
            self.features[split] = torch.from_numpy(f)
        self.dim = int(self.clipt.visual(self.features["train"][:1], self.features["train"][:1]).shape[1])
        self.device = device
        if texts is not None:
            distinct = sorted(set(texts))
            with torch.no_grad():
                table = dict(zip(distinct, backbone.encode_text(distinct).float().cpu(), strict=True))
            #: Text features per language episode, in ``arrays["lang"]``'s episode order.
            self.text_features = torch.stack([table[t] for t in texts])
        #: The instructions' training-side rewordings (``nlgoals.augment.TextBank``), with ``augment``.
        self.bank = None
        if augment:
            from nlgoals.augment import TextBank

            self.bank = TextBank.of_rows(backbone, texts, "tabletop", cache)

    @torch.no_grad()
    def __call__(self, split: str, first: np.ndarray, last: np.ndarray) -> torch.Tensor:
        f = self.features[split]
        return self.clipt.visual(f[torch.from_numpy(first)], f[torch.from_numpy(last)]).to(self.device)

    @torch.no_grad()
    def textual(self, episodes: np.ndarray, first: np.ndarray, augment: tuple | None = None) -> torch.Tensor:
        """Textual goals of language windows: episode ``episodes[i]``'s instruction with row
        ``first[i]``; ``augment`` = (probability, rng): some instructions reworded from the bank."""
        start = self.features["lang"][torch.from_numpy(first)]
        if augment is not None and self.bank is not None:
            text = self.bank.draw(episodes, *augment).to(start.device)
        else:
            text = self.text_features[torch.from_numpy(episodes)]
        return self.clipt.textual(text, start).to(self.device)


def concat_batches(*parts: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, ...]:
    """``batch_tensors`` outputs joined along the batch, time padded by repeating the last step
    (padding is masked by the lengths)."""
    steps = max(p[0].shape[1] for p in parts)

    def pad(x: torch.Tensor) -> torch.Tensor:
        extra = steps - x.shape[1]
        return x if extra == 0 else torch.cat([x, x[:, -1:].expand(-1, extra, *x.shape[2:])], dim=1)

    joined = [torch.cat([pad(p[k]) for p in parts]) for k in range(3)]
    return (*joined, torch.cat([p[3] for p in parts]))


def language_instructions(path: str | os.PathLike, split: str) -> list[str]:
    """The instruction of each ``split`` episode of a language dataset, in ``load_play``'s order."""
    from nlgoals.data.tabletop import SPLITS, open_dataset

    ds = open_dataset(path, "lang")
    ids = np.flatnonzero(ds.info()["split"] == SPLITS[split])
    return [ds[int(i)]["instruction"] for i in ids]


def batch_tensors(arrays: PlayArrays, windows: np.ndarray, size: int, device=None) -> tuple[torch.Tensor, ...]:
    """(frames uint8 (B, T, 3, S, S), proprio (B, T, 8), actions (B, T, 7), lens (B,), first row,
    last row) of a batch of windows, padded by repeating the last state; tensors on ``device``."""
    rows, lens = window_rows(arrays, windows)
    frames = torch.from_numpy(arrays.frames[size][rows]).to(device).permute(0, 1, 4, 2, 3)
    return (
        frames,
        torch.from_numpy(arrays.proprio[rows]).to(device),
        torch.from_numpy(arrays.actions[rows]).to(device),
        torch.from_numpy(lens),
        rows[:, 0],
        rows[np.arange(len(rows)), lens - 1],
    )


#: The columns ``action_metrics`` fills, in the log's order.
ACTION_METRICS = ("action_cos", "action_l1", "gripper_acc")


@torch.no_grad()
def action_metrics(sampled: torch.Tensor, target: torch.Tensor) -> dict[str, float]:
    """The reference's CALVIN metrics: cosine similarity of the 7-D actions, L1 over dims 0-5,
    gripper accuracy on sign(dim 6)."""
    return {
        "action_cos": float(functional.cosine_similarity(sampled, target, dim=-1).mean()),
        "action_l1": float((sampled[:, :6] - target[:, :6]).abs().mean()),
        "gripper_acc": float(((sampled[:, 6] > 0) == (target[:, 6] > 0)).float().mean()),
    }


def train_tabletop_gcbc(config: TabletopGCBCConfig, *, resume: bool = True, progress: bool = True) -> Path:
    """Train, writing ``out/checkpoint.pt`` after every epoch and ``out/log.csv`` as it goes;
    resumes from the checkpoint if there is one. Returns the checkpoint path."""
    if config.window_max > 0 and config.window_min > config.window_max:
        raise ValueError(f"window_min {config.window_min} > window_max {config.window_max}")
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(config.cache or out / "cache")
    from nlgoals.train.clipt import load_clipt

    _, clipt_ckpt = load_clipt(config.clipt)
    sizes = tuple(sorted({config.frame_size, int(clipt_ckpt["frame_size"])}))
    normaliser = ProprioNormaliser.from_dataset(config.data)
    device = resolve_device(config.device)
    arrays = {
        s: load_play(config.data, s, sizes, normaliser, cache, in_memory=config.frames_in_memory, progress=progress)
        for s in ("train", "val")
    }
    texts = None
    if not 0.0 <= config.text_goals < 1.0:
        raise ValueError(f"text_goals must be in [0, 1), got {config.text_goals}")
    n_text = round(config.text_goals * config.batch_size)
    check_probability("train.text_augment", config.text_augment)
    if config.text_augment and not n_text:
        raise ValueError("text_augment rewords the textual goals; it needs text_goals > 0")
    if config.text_goals > 0:
        if config.lang_data is None:
            raise ValueError("text_goals > 0 needs lang_data: a tabletop-lang dataset of instructed windows")
        arrays["lang"] = load_play(config.lang_data, "train", sizes, normaliser, cache, progress=progress, view="lang")
        texts = language_instructions(config.lang_data, "train")
    goals = Goals(config.clipt, arrays, cache, progress, device, texts, augment=config.text_augment > 0)
    config = dataclasses.replace(config, policy=dataclasses.replace(config.policy, spec_dim=goals.dim))
    torch.manual_seed(config.seed)
    policy = build_policy(config.policy)
    policy.vision.use_channels_last(device.type == "cpu")  # oneDNN's fast layout; same maths
    policy.to(device)
    optimiser = torch.optim.Adam(policy.parameters(), lr=config.lr)
    rng = np.random.default_rng(config.seed)
    per_epoch = len(
        play_windows(arrays["train"].lengths, config.window_min, config.window_max, config.window_stride, rng)
    )
    total_steps = config.epochs * (per_epoch // config.batch_size)
    if config.max_steps is not None:
        total_steps = min(total_steps, config.max_steps)
    schedule = scheduler(optimiser, config.lr_schedule, total_steps)
    lang_windows = None
    if n_text:
        # Language episodes are whole expert solutions, some shorter than window_min.
        lang_windows = play_windows(arrays["lang"].lengths, 1, config.window_max, 1, np.random.default_rng(config.seed))
    val_rng = np.random.default_rng(config.seed + 7)
    val_all = play_windows(arrays["val"].lengths, config.window_min, config.window_max, 1, val_rng)
    val_set = val_all[val_rng.permutation(len(val_all))[: config.val_windows]]
    ckpt_path = out / "checkpoint.pt"
    epoch, step = 0, 0
    ckpt = resumable_checkpoint(ckpt_path, KIND, config, "tabletop policy checkpoint", goals.sha256) if resume else None
    if ckpt is not None:
        policy.load_state_dict(ckpt["policy"])
        optimiser.load_state_dict(ckpt["optimiser"])  # moved to the parameters' device by torch
        schedule.load_state_dict(ckpt["scheduler"])
        epoch, step = ckpt["epoch"], ckpt["step"]
        torch.set_rng_state(ckpt["torch_rng"])
        if device.type == "cuda" and ckpt.get("cuda_rng") is not None:
            torch.cuda.set_rng_state(ckpt["cuda_rng"], device)
        rng = restore_generator(ckpt["window_rng"])
    bf16 = use_bf16(config.precision, device)
    (out / "config.json").write_text(json.dumps(dataclasses.asdict(config), indent=2) + "\n")
    header = ["split", "epoch", "step", "loss", *ACTION_METRICS, "frames_per_s", "goal_gain"]
    tensorboard = config.tensorboard and not finished(config, epoch, step)
    with TrainingLog(out, header, step=step, tensorboard=tensorboard) as log:

        def record(split: str, loss: float, metrics: dict, rate: float) -> None:
            row = [split, epoch, step, loss, *(metrics[k] for k in ACTION_METRICS), rate]
            log.row([*row, metrics.get("goal_gain", "")])  # validation rows only
            log.scalars(split, {"loss": loss, **metrics}, step)

        while not finished(config, epoch, step):
            windows = play_windows(
                arrays["train"].lengths, config.window_min, config.window_max, config.window_stride, rng
            )
            order = windows[rng.permutation(len(windows))]
            n_batches = len(order) // config.batch_size
            policy.train()
            bar = tqdm(range(n_batches), desc=f"epoch {epoch + 1}/{config.epochs}", disable=not progress, leave=False)
            losses, sampled, targets, frames_seen, t0 = [], [], [], 0, time.perf_counter()
            for b in bar:
                batch = order[b * config.batch_size : (b + 1) * config.batch_size - n_text]
                frames, proprio, actions, lens, first, last = batch_tensors(
                    arrays["train"], batch, config.frame_size, device
                )
                spec = goals("train", first, last)
                if n_text:  # the batch's other windows: language windows with their instruction
                    told = lang_windows[rng.integers(0, len(lang_windows), n_text)]
                    part = batch_tensors(arrays["lang"], told, config.frame_size, device)
                    frames, proprio, actions, lens = concat_batches((frames, proprio, actions, lens), part[:4])
                    reword = (config.text_augment, rng) if config.text_augment else None
                    spec = torch.cat([spec, goals.textual(told[:, 0], part[4], reword)])
                if config.proprio_noise > 0:
                    proprio = proprio + config.proprio_noise * torch.randn_like(proprio)
                with autocast(device, bf16):
                    out_ = policy(frames, proprio, spec, lens)
                out_ = float_outputs(out_)
                losses.append(optimiser_step(policy, optimiser, schedule, out_, actions, lens))
                step += 1
                with torch.no_grad():
                    sampled.append(policy.act(out_))
                    targets.append(pack_targets(actions, lens))
                frames_seen += int(lens.sum())
                if step % config.log_every == 0 or b == n_batches - 1:
                    metrics = action_metrics(torch.cat(sampled), torch.cat(targets))
                    rate = frames_seen / (time.perf_counter() - t0)
                    record("train", float(np.mean(losses[-config.log_every :])), metrics, rate)
                    sampled, targets = [], []
                    bar.set_postfix(
                        loss=f"{np.mean(losses[-config.log_every :]):.3f}", cos=f"{metrics['action_cos']:.2f}"
                    )
                if config.max_steps is not None and step >= config.max_steps:
                    break
            epoch += 1
            val_loss, val_metrics = evaluate_windows(policy, goals, arrays["val"], val_set, config)
            record("val", val_loss, val_metrics, float("nan"))
            save_run_checkpoint(
                ckpt_path,
                KIND,
                config,
                policy={k: v.cpu() for k, v in policy.state_dict().items()},
                optimiser=optimiser.state_dict(),
                scheduler=schedule.state_dict(),
                epoch=epoch,
                step=step,
                epoch_loss=float(np.mean(losses)) if losses else None,
                val_loss=val_loss,
                torch_rng=torch.get_rng_state(),
                cuda_rng=torch.cuda.get_rng_state(device) if device.type == "cuda" else None,
                window_rng=generator_state(rng),
                proprio_stats=normaliser.state(),
                clipt=goals.clipt_ckpt,
                clipt_sha256=goals.sha256,
            )
    return ckpt_path


@torch.no_grad()
def evaluate_windows(
    policy: CBCPolicy, goals: Goals, arrays: PlayArrays, windows: np.ndarray, config: TabletopGCBCConfig
) -> tuple[float, dict[str, float]]:
    """Mean DLML loss and action metrics over held-out windows (no proprio noise), and
    ``goal_gain``: how much worse (nats per step) the loss gets when each window is given another
    window's goal, i.e. how much the policy relies on its goal (0: it ignores it)."""
    policy.eval()
    losses, swapped, weights, sampled, targets = [], [], [], [], []
    gen = torch.Generator(goals.device).manual_seed(0)
    for lo in range(0, len(windows), 64):
        batch = windows[lo : lo + 64]
        frames, proprio, actions, lens, first, last = batch_tensors(arrays, batch, config.frame_size, goals.device)
        spec = goals("val", first, last)
        out_ = policy(frames, proprio, spec, lens)
        losses.append(float(policy.loss(out_, actions, lens)))
        # The windows are in random order, so the next one's goal is an unrelated goal.
        swapped.append(float(policy.loss(policy(frames, proprio, spec.roll(1, 0), lens), actions, lens)))
        weights.append(int(lens.sum()))
        sampled.append(policy.act(out_, generator=gen))
        targets.append(pack_targets(actions, lens))
    policy.train()
    loss = float(np.average(losses, weights=weights))
    metrics = action_metrics(torch.cat(sampled), torch.cat(targets))
    metrics["goal_gain"] = float(np.average(swapped, weights=weights)) - loss
    return loss, metrics


def add_arguments(p) -> None:
    """``nlgoals train-tabletop`` flags."""
    p.add_argument("--data", required=True, help="tabletop-play dataset or CALVIN directory (with rgb_static)")
    p.add_argument("--clipt", required=True, help="CLIPT checkpoint for the visual goals (thesis: 2P)")
    p.add_argument("--out", required=True, help="run directory (checkpoint.pt, log.csv, config.json)")
    p.add_argument("--frame-size", type=int, default=224, help="policy frame size (thesis 224)")
    p.add_argument("--hidden", type=int, default=2048, help="GRU hidden size (thesis 2048)")
    p.add_argument("--window-min", type=int, default=16)
    p.add_argument("--window-max", type=int, default=32)
    p.add_argument("--window-stride", type=int, default=1, help="a window every this many states per epoch")
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--lr", type=float, default=5e-5)
    p.add_argument("--lr-schedule", choices=["constant", "cosine"], default="constant")
    p.add_argument("--max-steps", type=int, default=None)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--precision", choices=["auto", "bf16", "fp32"], default="auto")
    p.add_argument("--cache", default=None, help="decoded-frame and feature cache (default OUT/cache)")
    p.set_defaults(run=_run)


def _run(args) -> int:
    config = TabletopGCBCConfig(
        data=args.data,
        clipt=args.clipt,
        out=args.out,
        policy=tabletop_policy_config(args.hidden),
        frame_size=args.frame_size,
        window_min=args.window_min,
        window_max=args.window_max,
        window_stride=args.window_stride,
        batch_size=args.batch_size,
        epochs=args.epochs,
        lr=args.lr,
        lr_schedule=args.lr_schedule,
        max_steps=args.max_steps,
        seed=args.seed,
        precision=args.precision,
        cache=args.cache,
    )
    print(f"wrote {train_tabletop_gcbc(config)}")
    return 0
