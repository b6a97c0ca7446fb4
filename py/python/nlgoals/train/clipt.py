"""Training CLIPT on cached backbone features (thesis §3.4, spec §1.4-1.5).

Phases: ``1p`` trains MLP_vis (and the temperature) against the backbone's raw text features;
``2p`` starts from a 1P checkpoint, freezes MLP_vis and trains a new MLP_txt on [start ; text];
``single`` trains both heads jointly from scratch (the thesis' failed recipe). ``random_pairs``
pairs each trajectory with another episode's instruction (the thesis' control). Adam at 5e-5;
early stopping on the validation loss with patience 3, keeping the best epoch's weights (the thesis;
the reference kept the last epoch in phase 2)."""

from __future__ import annotations

import csv
import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from nlgoals.augment import check_probability
from nlgoals.checkpoint import read_kind, save_checkpoint
from nlgoals.features import Features
from nlgoals.models.clipt import CLIPT, CLIPTConfig
from nlgoals.reproducibility import pinned_threads

PHASES = ("1p", "2p", "single")


@dataclass
class CLIPTHyperparams:
    """How CLIPT is trained: its heads, optimiser, early stopping and data subset (what an
    experiment's ``clipt`` holds; the phase and output are ``CLIPTTrainConfig``'s)."""

    clipt: CLIPTConfig = field(default_factory=CLIPTConfig)
    lr: float = 5e-5
    batch_size: int = 64
    max_epochs: int = 50
    patience: int = 3
    #: Episodes drawn from the train split (the reference: 70,000), then split 90/10 train/val.
    train_subset: int | None = 70_000
    val_fraction: float = 0.1
    seed: int = 1
    #: Phase 2: weight of a term pulling each textual embedding onto its own trajectory's (frozen)
    #: visual embedding, 1 - cos(t_i, v_i), beside the contrastive loss. 0 is the thesis. The
    #: contrastive loss alone aligns the modalities only up to a gap (on BabyAI's templated
    #: missions, cos(t_i, v_i) ~0.17 with the stand-in backbone), and a policy trained on visual
    #: goals then reads textual ones as noise.
    align: float = 0.0
    #: Paraphrase augmentation: the probability that a training pair's instruction is replaced by
    #: one of its training-side rewordings (``nlgoals.augment``; the thesis §4.3.2 trained on
    #: paraphrases). 0: the instructions as they are. Validation always scores the instructions.
    augment: float = 0.0


@dataclass(kw_only=True)
class CLIPTTrainConfig(CLIPTHyperparams):
    """One CLIPT run over a features file (``nlgoals.features``): the hyperparameters, the phase and
    where it writes."""

    out: str
    phase: str = "1p"
    #: The 1P checkpoint phase 2 starts from.
    init: str | None = None
    random_pairs: bool = False


def _config_dict(config: CLIPTTrainConfig) -> dict:
    return dataclasses.asdict(config)


def config_from_dict(d: dict) -> CLIPTTrainConfig:
    """Inverse of ``dataclasses.asdict`` for ``CLIPTTrainConfig``."""
    d = dict(d)
    d["clipt"] = CLIPTConfig(**d["clipt"])
    return CLIPTTrainConfig(**d)


def load_clipt(path) -> tuple[CLIPT, dict]:
    """A trained CLIPT (eval mode, frozen) and its raw checkpoint (config, backbone reference)."""
    ckpt = read_kind(path, "CLIPT checkpoint", ("clipt",))
    return clipt_from_checkpoint(ckpt), ckpt


def clipt_from_checkpoint(ckpt: dict) -> CLIPT:
    """The frozen CLIPT of a checkpoint dict (as saved by ``train_clipt``, or embedded in a GCBC one)."""
    model = CLIPT(CLIPTConfig(**ckpt["config"]["clipt"]))
    model.load_state_dict(ckpt["clipt"])
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model


def split_ids(features: Features, config: CLIPTTrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """(train ids, val ids): a seeded subset of the train split, cut 90/10."""
    ids = features.ids("train")
    rng = np.random.default_rng(config.seed)
    ids = rng.permutation(ids)
    if config.train_subset is not None:
        ids = ids[: config.train_subset]
    n_val = max(1, round(len(ids) * config.val_fraction))
    return ids[n_val:], ids[:n_val]


def _text_rows(features: Features, ids: np.ndarray, pairing: np.ndarray | None) -> np.ndarray:
    return ids if pairing is None else pairing[ids]


def batch_loss(
    model: CLIPT, features: Features, ids: np.ndarray, pairing=None, align: float = 0.0, text=None
) -> torch.Tensor:
    """The training objective on one batch: the contrastive loss, plus ``align`` times the mean
    1 - cos(textual, visual) of the matching pairs. ``text``: the pairs' text features (default:
    the features file's instructions)."""
    start, end = features.torch("start", ids), features.torch("end", ids)
    if text is None:
        text = features.torch("text", _text_rows(features, ids, pairing))
    loss = model.loss(start, end, text)
    if align:
        cos = torch.nn.functional.cosine_similarity(model.textual(text, start), model.visual(start, end).detach())
        loss = loss + align * (1 - cos).mean()
    return loss


@torch.no_grad()
def mean_loss(
    model: CLIPT, features: Features, ids: np.ndarray, batch_size: int, pairing=None, align: float = 0.0
) -> float:
    """Mean objective (``batch_loss``) over ``ids`` in batches of ``batch_size`` (the last one partial)."""
    if len(ids) < 2:
        raise ValueError(f"the validation split has {len(ids)} episodes; the contrastive loss needs at least 2")
    total, count = 0.0, 0
    for lo in range(0, len(ids), batch_size):
        b = ids[lo : lo + batch_size]
        if len(b) < 2:
            continue  # a batch of one has no negatives
        loss = batch_loss(model, features, b, pairing, align)
        total, count = total + float(loss) * len(b), count + len(b)
    return total / count


def train_clipt(
    config: CLIPTTrainConfig, features: Features, backbone_ref: dict, *, progress: bool = True, bank=None
) -> Path:
    """Train one phase; writes ``out/clipt.pt`` (best epoch) and ``out/log.csv``. A finished run
    with the same configuration is reused, not retrained. It runs on one thread (two MLPs: little to
    gain from more), so the weights are the same bits whatever the caller's thread count.
    ``bank``: the ``nlgoals.augment.TextBank`` of ``features`` (needed when ``config.augment`` > 0)."""
    with pinned_threads(1):
        return _train(config, features, backbone_ref, progress, bank)


def _train(config: CLIPTTrainConfig, features: Features, backbone_ref: dict, progress: bool, bank) -> Path:
    if config.phase not in PHASES:
        raise ValueError(f"phase must be one of {PHASES}, got {config.phase!r}")
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    clipt_cfg = dataclasses.replace(
        config.clipt, emb_dim=features.start.shape[1], contextualize_text=config.phase != "1p"
    )
    config = dataclasses.replace(config, clipt=clipt_cfg)
    ckpt_path = out / "clipt.pt"
    if ckpt_path.exists():
        saved = read_kind(ckpt_path, "CLIPT checkpoint", ("clipt",))
        if saved.get("finished") and saved["config"] == _config_dict(config) and saved["digest"] == features.digest:
            return ckpt_path
    torch.manual_seed(config.seed)
    model = CLIPT(clipt_cfg)
    if config.phase == "2p":
        if config.init is None:
            raise ValueError("phase 2p needs init: the 1P checkpoint")
        phase1, _ = load_clipt(config.init)
        if phase1.textual_head is not None:
            raise ValueError(f"{config.init} is not a phase-1 CLIPT (it has a textual head)")
        # The visual head and temperature come from 1P; the textual head is new (spec §1.4).
        missing = model.load_state_dict(phase1.state_dict(), strict=False)
        assert all(k.startswith("textual_head.") for k in missing.missing_keys), missing
        model.freeze_visual()
    if config.align and config.phase != "2p":
        raise ValueError(f"align pulls the textual head onto the frozen visual one: phase 2p only, not {config.phase}")
    align = config.align
    check_probability("clipt.augment", config.augment)
    if config.augment and bank is None:
        raise ValueError("clipt.augment > 0 needs the text bank of the features (nlgoals.augment.TextBank)")
    augment_rng = np.random.default_rng(config.seed + 23)
    params = [p for p in model.parameters() if p.requires_grad]
    optimiser = torch.optim.Adam(params, lr=config.lr)
    train_ids, val_ids = split_ids(features, config)
    rng = np.random.default_rng(config.seed + 17)
    pairing = rng.permutation(len(features)) if config.random_pairs else None
    best, best_state, best_epoch, bad = float("inf"), None, -1, 0
    history = []
    with open(out / "log.csv", "w", newline="") as f:
        log = csv.writer(f)
        log.writerow(["epoch", "train_loss", "val_loss", "scale", "seconds"])
        for epoch in range(config.max_epochs):
            t0 = time.perf_counter()
            model.train()
            order = rng.permutation(train_ids)
            losses = []
            batches = range(0, len(order) - config.batch_size + 1, config.batch_size)
            for lo in tqdm(batches, desc=f"CLIPT {config.phase} epoch {epoch + 1}", disable=not progress, leave=False):
                b = order[lo : lo + config.batch_size]
                text = None
                if config.augment:
                    text = bank.draw(_text_rows(features, b, pairing), config.augment, augment_rng)
                loss = batch_loss(model, features, b, pairing, align, text)
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                optimiser.step()
                model.after_step()
                losses.append(loss.item())
            model.eval()
            val = mean_loss(model, features, val_ids, config.batch_size, pairing, align)
            if not np.isfinite(val):
                raise FloatingPointError(f"CLIPT {config.phase}: validation loss is {val} at epoch {epoch}")
            history.append({"epoch": epoch, "train_loss": float(np.mean(losses)), "val_loss": val})
            log.writerow([epoch, np.mean(losses), val, float(model.scale().detach()), time.perf_counter() - t0])
            f.flush()
            if val < best:
                best, best_epoch, bad = val, epoch, 0
                best_state = {k: v.clone() for k, v in model.state_dict().items()}
            else:
                bad += 1
                if bad >= config.patience:
                    break
    if best_state is None:
        raise ValueError(f"CLIPT {config.phase}: max_epochs must be >= 1, got {config.max_epochs}")
    model.load_state_dict(best_state)
    save_checkpoint(
        {
            "kind": "clipt",
            "config": _config_dict(config),
            "clipt": model.state_dict(),
            "backbone": backbone_ref,
            "digest": features.digest,
            # The frame size the backbone saw, so evaluation renders goals the same way.
            "frame_size": features.frame_size,
            "best_epoch": best_epoch,
            "best_val_loss": best,
            "history": history,
            "finished": True,
        },
        ckpt_path,
    )
    return ckpt_path


def add_arguments(p) -> None:
    """``nlgoals train-clipt`` flags."""
    p.add_argument("--data", required=True, help="a babyai-play or tabletop-lang dataset directory")
    p.add_argument("--backbone", required=True, help="backbone.pt from pretrain-backbone, or openclip:MODEL:PRETRAINED")
    p.add_argument("--out", required=True, help="run directory (clipt.pt, log.csv)")
    p.add_argument("--phase", choices=PHASES, default="1p")
    p.add_argument("--init", default=None, help="the 1P checkpoint (phase 2p)")
    p.add_argument("--random-pairs", action="store_true", help="pair trajectories with random instructions (control)")
    p.add_argument("--lr", type=float, default=5e-5)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--max-epochs", type=int, default=50)
    p.add_argument("--patience", type=int, default=3)
    p.add_argument("--train-subset", type=int, default=70_000)
    p.add_argument("--frame-size", type=int, default=64, help="frames the backbone sees (224 for CLIP)")
    p.add_argument("--feature-cache", default=None, help="feature cache directory (default OUT/features)")
    p.add_argument("--reference-compat", action="store_true", help="raw clamped temperature, [text ; start] input")
    p.add_argument(
        "--align", type=float, default=0.0, help="2p: weight pulling textual onto visual embeddings (0: the thesis)"
    )
    p.add_argument(
        "--augment", type=float, default=0.0, help="probability of a training-side rewording per pair (0: none)"
    )
    p.set_defaults(run=_run)


def _run(args) -> int:
    from nlgoals.backbones import backbone_from_arg
    from nlgoals.data import cached_features

    backbone = backbone_from_arg(args.backbone)
    cache = args.feature_cache or f"{args.out}/features"
    feats = cached_features(backbone, args.data, cache, frame_size=args.frame_size)
    config = CLIPTTrainConfig(
        out=args.out,
        phase=args.phase,
        init=args.init,
        clipt=CLIPTConfig(exp_temperature=not args.reference_compat, text_first=args.reference_compat),
        random_pairs=args.random_pairs,
        lr=args.lr,
        batch_size=args.batch_size,
        max_epochs=args.max_epochs,
        patience=args.patience,
        train_subset=args.train_subset,
        align=args.align,
        augment=args.augment,
    )
    bank = None
    if args.augment:
        from nlgoals.augment import TextBank
        from nlgoals.data import world_of

        bank = TextBank.of_features(backbone, feats, world_of(args.data), cache)
    path = train_clipt(config, feats, backbone.reference(), bank=bank)
    _, ckpt = load_clipt(path)
    print(f"wrote {path}: best epoch {ckpt['best_epoch']}, validation loss {ckpt['best_val_loss']:.4f}")
    return 0
