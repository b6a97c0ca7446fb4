"""The stages both experiments share: generating a dataset, the frozen backbone (OpenCLIP, or the
embedded one pre-trained once), CLIPT's four trainings with their checks, and the task classifier.

Each stage is skipped when its output exists, so an interrupted experiment resumes. An experiment
passes its own configuration (``exp.backbone``, ``exp.clipt``, ``exp.clipt_checks``; its
``load_experiment`` has applied ``reference_compat``) and, for world-specific checks, a callback.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import nlgoals_rs
from nlgoals.config import extend
from nlgoals.experiments.gmg_tables import fmt, mean_se
from nlgoals.train.backbone import PretrainHyperparams
from nlgoals.train.clipt import CLIPTHyperparams

#: The experiments' ``--scale`` presets.
SCALES = ("tiny", "small", "paper")


@dataclass
class BackboneConfig:
    """The frozen backbone: "embedded" (pre-trained here, ``pretrain``) or "openclip"."""

    kind: str = "embedded"
    #: The embedded backbone's text side: "embedded" (a word-level BiGRU trained with the image
    #: tower) or "minilm" (the frozen pre-trained all-MiniLM-L6-v2, the image tower trained to meet
    #: it: locked-text tuning). It sets ``pretrain.model.text`` and, for "minilm", ``emb_dim`` (384).
    text: str = "embedded"
    #: The embedded backbone's sizes and pre-training (its ``model.image_size`` is the frame size).
    pretrain: PretrainHyperparams = field(default_factory=lambda: PretrainHyperparams(epochs=8))
    #: OpenCLIP architecture and checkpoint (a local file or cache tag; never downloaded).
    openclip_model: str = "ViT-L-14"
    openclip_pretrained: str = "laion2b_s32b_b82k"
    #: Frame size the OpenCLIP model sees (its processor's).
    openclip_frame_size: int = 224

    @property
    def frame_size(self) -> int:
        """Frame size the backbone sees."""
        return self.pretrain.model.image_size if self.kind == "embedded" else self.openclip_frame_size

    @property
    def label(self) -> str:
        """What the backbone is, in words, for results tables."""
        if self.kind != "embedded":
            return f"OpenCLIP {self.openclip_model}"
        text = "frozen MiniLM" if self.text == "minilm" else "embedded BiGRU"
        return f"embedded image tower, {text} text side"


@dataclass
class CLIPTChecks:
    """The checks beside CLIPT's training (top-k table, similarity matrices, UMAP plots)."""

    #: Held-out pairs of the top-k table and the similarity matrices.
    sample: int = 256
    #: Held-out GoTo episodes embedded for the UMAP plots.
    umap_points: int = 6000


def reference_clipt(hyper: CLIPTHyperparams, compat: bool) -> CLIPTHyperparams:
    """``hyper`` with CLIPT's head as the reference code had it (un-exponentiated clamped
    temperature, the [text ; start] input) when ``compat``."""
    if not compat:
        return hyper
    return dataclasses.replace(hyper, clipt=dataclasses.replace(hyper.clipt, exp_temperature=False, text_first=True))


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _flat(d, prefix: str = "") -> dict:
    if not isinstance(d, dict):
        return {prefix: d}
    return {k: v for key, value in d.items() for k, v in _flat(value, f"{prefix}{key}.").items()} or {prefix: d}


def start_run(out: Path, exp) -> None:
    """Create ``out`` and record ``exp`` in ``out/config.json``. A directory an earlier invocation
    started with another configuration is refused: its finished stages would be reused silently."""
    out.mkdir(parents=True, exist_ok=True)
    now = json.loads(json.dumps(dataclasses.asdict(exp)))
    path = out / "config.json"
    if path.exists():
        before, after = _flat(json.loads(path.read_text())), _flat(now)
        changed = sorted(k.rstrip(".") for k in before.keys() | after.keys() if before.get(k) != after.get(k))
        if changed:
            raise ValueError(
                f"{path} records another configuration (differs in {', '.join(changed[:6])}"
                f"{', ...' if len(changed) > 6 else ''}); its finished stages would be reused: "
                "pass a new --out, or delete the directory"
            )
    path.write_text(json.dumps(now, indent=2) + "\n")


def generate_dataset(out: Path, preset_name: str, episodes: int, val: int, seed: int, extra: tuple = ()) -> None:
    """``gen-dataset`` into ``out`` unless it is finished; an interrupted run is resumed."""
    if (out / "manifest.json").exists():
        return
    argv = ["--preset", preset_name, "--episodes", str(episodes), "--val-episodes", str(val)]
    argv += ["--seed", str(seed), "--out", str(out), *extra]
    if (out / "config.json").exists():
        argv.append("--resume")
    nlgoals_rs.gen_dataset_main(argv)


def backbone_stage(exp, out: Path, play: Path, progress: bool, *, words: str = "babyai", pairs=None):
    """The experiment's backbone: OpenCLIP, or the embedded one pre-trained once into
    ``out/backbone`` on ``play`` (BabyAI's loaders, or ``pairs()``'s train/val batches)."""
    from nlgoals.backbones import load_backbone, load_backbone_file

    b = exp.backbone
    if b.kind == "openclip":
        from nlgoals.backbones.openclip import OpenCLIPBackbone

        return load_backbone(OpenCLIPBackbone.reference_for(b.openclip_model, b.openclip_pretrained))
    if b.kind != "embedded":
        raise ValueError(f"backbone.kind must be 'embedded' or 'openclip', got {b.kind!r}")
    from nlgoals.train.backbone import PretrainConfig, pretrain_backbone

    if b.pretrain.model.words != words:
        raise ValueError(
            f"backbone.pretrain.model.words is {b.pretrain.model.words!r}; this world's missions need {words!r}"
        )
    model = pretrain_model(b)
    path = out / "backbone" / "backbone.pt"
    if not path.exists():
        log(f"pre-training the embedded backbone ({model.text} text) on {play.name}")
        pretrain_backbone(
            extend(PretrainConfig, b.pretrain, data=str(play), out=str(path), model=model),
            progress=progress,
            **(pairs() if pairs else {}),
        )
    return load_backbone_file(path)


def pretrain_model(b: BackboneConfig):
    """The embedded backbone's ``EmbeddedConfig``: ``b.pretrain.model`` with ``b.text``'s text side
    (a "minilm" text side fixes ``emb_dim`` to the sentence encoder's width)."""
    from nlgoals.backbones.embedded import with_text_side

    m = b.pretrain.model
    if m.text != "embedded" and m.text != b.text:
        raise ValueError(
            f"backbone.text is {b.text!r} but backbone.pretrain.model.text is {m.text!r}: set backbone.text only"
        )
    return with_text_side(m, b.text)


#: The CLIPT checks' rows (thesis Table 4.3): label, checkpoint, mask.
CLIPT_VARIANTS = (
    ("CLIPT-2P (baseline)", "2p", "none"),
    ("masked second half", "2p", "second_half"),
    ("single phase", "single", "none"),
    ("random pairs", "random", "none"),
    ("CLIPT-1P", "1p", "none"),
)


def clipt_stage(
    exp, out: Path, feats, backbone, progress: bool, extras, *, world: str = "babyai", controls: bool = True
) -> dict[str, Path]:
    """CLIPT 1P, 2P and (``controls``) the single-phase and random-pair controls, then their checks
    (top-k table, similarity matrices) and the world's own, ``extras(exp, out, feats, paths)``.
    With ``clipt.augment`` every phase trains on ``world``'s training-side rewordings too
    (``nlgoals.augment``)."""
    from nlgoals.eval.clipt import plot_similarity, sample_ids, similarity, top_k_accuracy, top_k_table
    from nlgoals.train.clipt import CLIPTTrainConfig, load_clipt, train_clipt

    c = exp.clipt
    ref = backbone.reference()
    bank = None
    if c.augment:
        from nlgoals.augment import TextBank

        log(f"CLIPT: the text bank of {world}'s training-side rewordings")
        bank = TextBank.of_features(backbone, feats, world, out / "features")

    def run(name: str, phase: str, init=None, random_pairs=False) -> Path:
        log(f"CLIPT {name}")
        cfg = extend(
            CLIPTTrainConfig,
            c,
            align=c.align if phase == "2p" else 0.0,  # the alignment term is phase 2's
            out=str(out / "clipt" / name),
            phase=phase,
            init=str(init) if init else None,
            random_pairs=random_pairs,
        )
        return train_clipt(cfg, feats, ref, progress=progress, bank=bank)

    paths = {"1p": run("1p", "1p")}
    paths["2p"] = run("2p", "2p", init=paths["1p"])
    if controls:
        paths["single"] = run("single", "single")
        paths["random"] = run("random-pairs", "single", random_pairs=True)  # the thesis' control
    table_path = out / "clipt" / "top_k.md"
    # The checks are redone whenever any CLIPT checkpoint changed (e.g. retrained under another config).
    digest = hashlib.sha256(b"".join(paths[k].read_bytes() for k in sorted(paths))).hexdigest()
    key_path = out / "clipt" / "checks.sha256"
    if not key_path.exists() or key_path.read_text().strip() != digest:
        derived = [out / "clipt" / n for n in ("task_classifier.md", "task_top_k.md", "text_goals.json")]
        for stale in [table_path, *derived, *(out / "clipt").glob("umap-*.png")]:
            stale.unlink(missing_ok=True)
    if not table_path.exists():
        n = exp.clipt_checks.sample
        ids = sample_ids(feats, n, seed=0)
        rows = {}
        for label, key, mask in CLIPT_VARIANTS:
            if key not in paths:
                continue
            model, _ = load_clipt(paths[key])
            model.set_mask(mask)
            sim = similarity(model, feats, ids)
            rows[label] = top_k_accuracy(sim)
            slug = label.split(" (")[0].replace(" ", "-").lower()
            plot_similarity(sim, out / "clipt" / f"similarity-{slug}.png", f"{label}: {n} held-out pairs")
        table_path.write_text(top_k_table(rows) + "\n")
    extras(exp, out, feats, paths)
    key_path.write_text(digest + "\n")
    return paths


def task_classifier_table(out: Path, feats, paths: dict[str, Path]) -> None:
    """``clipt/task_classifier.md``: the classifier on CLIPT-1P visual embeddings, tested on both
    modalities (appendix A.3; 3 seeds), unless it exists."""
    from nlgoals.eval.clipt import task_classifier
    from nlgoals.train.clipt import CLIPTTrainConfig, load_clipt, split_ids

    held_out = feats.ids("val")
    md = out / "clipt" / "task_classifier.md"
    if not md.exists():
        model, ck = load_clipt(paths["1p"])
        train_ids, val_ids = split_ids(
            feats, CLIPTTrainConfig(out="", **{k: ck["config"][k] for k in ("train_subset", "val_fraction", "seed")})
        )
        runs = [task_classifier(model, feats, train_ids, val_ids, held_out, seed=s) for s in (0, 1, 2)]
        lines = ["| split | visual | textual |", "|---|---|---|"]
        for split in ("val", "test"):
            cells = [fmt(*mean_se([r[f"{split}_{m}"] for r in runs])) for m in ("visual", "textual")]
            lines.append(f"| {split} | " + " | ".join(cells) + " |")
        md.write_text("\n".join(lines) + "\n")
