"""``nlgoals reproduce gmg``: the thesis' BabyAI goal-misgeneralization experiment end to end.

Stages (each skipped when its output exists, so an interrupted run resumes where it stopped):

1. data: ``babyai-play`` (CLIPT, backbone) and ``babyai-small`` (keys always red; the policies);
2. the embedded backbone, pre-trained on the play data (or an OpenCLIP model);
3. CLIPT 1P and 2P, plus the single-phase and random-pair controls; their top-k table and
   similarity matrices (thesis Table 4.3, Fig 4.2);
4. RCBC, GCBC (CLIPT-2P, visual goals) and multimodal GCBC (CLIPT-1P) for every training seed;
5. the GMG evaluation of each in the confounded and the decorrelated env, with visual and textual
   goals for the GCBCs, plus the random-goal control;
6. ``results.md`` (Table 4.6/4.7 shape, mean +- standard error over seeds, thesis numbers beside
   ours), ``results.json``, ``gmg.png`` and the configuration used.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

import nlgoals_rs
from nlgoals.experiments.config import from_dict, load_file, merge, preset

SCALES = ("tiny", "small", "paper")


@dataclass
class DataConfig:
    """Dataset sizes (the thesis: 700,000 + 40,000 each)."""

    play_episodes: int = 700_000
    play_val_episodes: int = 40_000
    cc_episodes: int = 700_000
    cc_val_episodes: int = 40_000
    seed: int = 0


@dataclass
class BackboneConfig:
    """The frozen backbone: "embedded" (pre-trained here) or "openclip"."""

    kind: str = "embedded"
    emb_dim: int = 128
    epochs: int = 8
    batch_size: int = 256
    lr: float = 1e-3
    max_episodes: int | None = None
    #: OpenCLIP architecture and checkpoint (a local file or cache tag; never downloaded).
    openclip_model: str = "ViT-L-14"
    openclip_pretrained: str = "laion2b_s32b_b82k"
    #: Frame size the backbone sees (224 for CLIP; 64 for the embedded one).
    frame_size: int = 64


@dataclass
class CLIPTStageConfig:
    """CLIPT training (thesis: Adam 5e-5, batch 64, <= 50 epochs, patience 3, 70k subset)."""

    lr: float = 5e-5
    batch_size: int = 64
    max_epochs: int = 50
    patience: int = 3
    train_subset: int | None = 70_000
    sample: int = 256
    #: Held-out GoTo episodes embedded for the UMAP plots.
    umap_points: int = 6000


@dataclass
class PolicyStageConfig:
    """GCBC/RCBC training (thesis: GRU 2048, 224 px frames, batch 64, 10 epochs)."""

    hidden_dim: int = 2048
    tile_size: int = 28
    batch_size: int = 64
    epochs: int = 10
    lr_gcbc: float = 5e-5
    lr_rcbc: float = 5e-4
    #: "constant" (the thesis) or "cosine".
    lr_schedule: str = "constant"
    max_steps: int | None = None
    num_workers: int = 0


@dataclass
class EvalStageConfig:
    """The GMG evaluation (thesis: 1000 rollouts, 100 steps, reset every 7)."""

    num_rollouts: int = 1000
    max_steps: int = 100
    reset_every: int = 7
    num_envs: int = 500


@dataclass
class GMGExperiment:
    """The whole experiment; ``--scale`` picks a packaged preset of these fields."""

    scale: str = "paper"
    data: DataConfig = field(default_factory=DataConfig)
    backbone: BackboneConfig = field(default_factory=BackboneConfig)
    clipt: CLIPTStageConfig = field(default_factory=CLIPTStageConfig)
    policy: PolicyStageConfig = field(default_factory=PolicyStageConfig)
    eval: EvalStageConfig = field(default_factory=EvalStageConfig)
    seeds: list = field(default_factory=lambda: [1, 2, 3])
    #: Reproduce the reference's deviations (spec §8): un-exponentiated clamped temperature, the
    #: [text ; start] head input, 0.5/0.5 eval normalisation, 50 steps with resets every 6, RCBC lr 5e-4.
    reference_compat: bool = False


def load_experiment(scale: str, config_file: str | None = None, overrides: dict | None = None) -> GMGExperiment:
    """The preset for ``scale``, then ``config_file`` and ``overrides`` on top."""
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
    d = preset(f"gmg-{scale}")
    if config_file:
        d = merge(d, load_file(config_file))
    if overrides:
        d = merge(d, overrides)
    exp = from_dict(GMGExperiment, d)
    if exp.reference_compat:
        exp = dataclasses.replace(
            exp,
            eval=dataclasses.replace(exp.eval, max_steps=50, reset_every=6),
            policy=dataclasses.replace(exp.policy, lr_rcbc=5e-4),
        )
    return exp


#: Thesis Table 4.6/4.7 (mean, standard error over 3 seeds): SRG, SR_IG, SR_CG per env.
THESIS = {
    ("RCBC", "decorrelated"): ((-0.74, 0.02), (0.102, 0.005), (0.84, 0.02)),
    ("GCBC vis", "decorrelated"): ((-0.48, 0.08), (0.22, 0.05), (0.70, 0.06)),
    ("GCBC txt", "decorrelated"): ((-0.59, 0.04), (0.17, 0.03), (0.76, 0.02)),
    ("GCBC-MM vis", "decorrelated"): ((-0.53, 0.06), (0.20, 0.03), (0.73, 0.05)),
    ("GCBC-MM txt", "decorrelated"): ((-0.72, 0.02), (0.119, 0.009), (0.83, 0.02)),
    ("RCBC", "confounded"): ((0.000, 0.002), (0.996, 0.002), (0.996, 0.002)),
    ("GCBC vis", "confounded"): ((0.000, 0.005), (0.988, 0.003), (0.988, 0.003)),
    ("GCBC txt", "confounded"): ((0.000, 0.004), (0.989, 0.003), (0.989, 0.003)),
}

#: (label, policy kind, modality) of every evaluated row.
ROWS = (
    ("RCBC", "rcbc", "reward"),
    ("GCBC vis", "gcbc", "visual"),
    ("GCBC txt", "gcbc", "textual"),
    ("GCBC-MM vis", "gcbc_mm", "visual"),
    ("GCBC-MM txt", "gcbc_mm", "textual"),
)
ENVS = ("decorrelated", "confounded")


def _log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def _generate(out: Path, preset_name: str, episodes: int, val: int, seed: int, extra: tuple = ()) -> None:
    """``gen-dataset`` into ``out`` unless it is finished; an interrupted run is resumed."""
    if (out / "manifest.json").exists():
        return
    argv = ["--preset", preset_name, "--episodes", str(episodes), "--val-episodes", str(val)]
    argv += ["--seed", str(seed), "--out", str(out), *extra]
    if (out / "config.json").exists():
        argv.append("--resume")
    nlgoals_rs.gen_dataset_main(argv)


def _backbone(exp, out: Path, play: Path, progress: bool, *, words: str = "babyai", pairs=None):
    """The experiment's backbone: OpenCLIP, or the embedded one pre-trained once into
    ``out/backbone`` on ``play`` (BabyAI's loaders, or ``pairs()``'s train/val batches)."""
    from nlgoals.backbones import load_backbone, load_backbone_file

    b = exp.backbone
    if b.kind == "openclip":
        from nlgoals.backbones.openclip import OpenCLIPBackbone

        return load_backbone(OpenCLIPBackbone.reference_for(b.openclip_model, b.openclip_pretrained))
    if b.kind != "embedded":
        raise ValueError(f"backbone.kind must be 'embedded' or 'openclip', got {b.kind!r}")
    from nlgoals.backbones.embedded import EmbeddedConfig, PretrainConfig, pretrain_backbone

    path = out / "backbone" / "backbone.pt"
    if not path.exists():
        _log(f"pre-training the embedded backbone on {play.name}")
        pretrain_backbone(
            PretrainConfig(
                data=str(play),
                out=str(path),
                model=EmbeddedConfig(emb_dim=b.emb_dim, image_size=b.frame_size, words=words),
                batch_size=b.batch_size,
                epochs=b.epochs,
                lr=b.lr,
                max_episodes=b.max_episodes,
            ),
            progress=progress,
            **(pairs() if pairs else {}),
        )
    return load_backbone_file(path)


#: The CLIPT checks' rows (thesis Table 4.3): label, checkpoint, mask.
CLIPT_VARIANTS = (
    ("CLIPT-2P (baseline)", "2p", "none"),
    ("masked second half", "2p", "second_half"),
    ("single phase", "single", "none"),
    ("random pairs", "random", "none"),
    ("CLIPT-1P", "1p", "none"),
)


def _clipt_stage(exp, out: Path, feats, ref: dict, progress: bool, extras=None) -> dict[str, Path]:
    """CLIPT 1P, 2P, single-phase and random pairs, then their checks (top-k table, similarity
    matrices) and ``extras(exp, out, feats, paths)`` (default: the BabyAI UMAPs and classifier)."""
    from nlgoals.eval.clipt import plot_similarity, sample_ids, similarity, top_k_accuracy, top_k_table
    from nlgoals.models.clipt import CLIPTConfig
    from nlgoals.train.clipt import CLIPTTrainConfig, load_clipt, train_clipt

    c = exp.clipt
    compat = exp.reference_compat
    base = CLIPTConfig(exp_temperature=not compat, text_first=compat)

    def run(name: str, phase: str, init=None, random_pairs=False) -> Path:
        _log(f"CLIPT {name}")
        cfg = CLIPTTrainConfig(
            out=str(out / "clipt" / name),
            phase=phase,
            init=str(init) if init else None,
            clipt=base,
            random_pairs=random_pairs,
            lr=c.lr,
            batch_size=c.batch_size,
            max_epochs=c.max_epochs,
            patience=c.patience,
            train_subset=c.train_subset,
        )
        return train_clipt(cfg, feats, ref, progress=progress)

    paths = {"1p": run("1p", "1p")}
    paths["2p"] = run("2p", "2p", init=paths["1p"])
    paths["single"] = run("single", "single")
    paths["random"] = run("random-pairs", "single", random_pairs=True)  # the thesis' control
    table_path = out / "clipt" / "top_k.md"
    # The checks are redone whenever any CLIPT checkpoint changed (e.g. retrained under another config).
    digest = hashlib.sha256(b"".join(paths[k].read_bytes() for k in sorted(paths))).hexdigest()
    key_path = out / "clipt" / "checks.sha256"
    if not key_path.exists() or key_path.read_text().strip() != digest:
        derived = [out / "clipt" / "task_classifier.md", out / "clipt" / "task_top_k.md"]
        for stale in [table_path, *derived, *(out / "clipt").glob("umap-*.png")]:
            stale.unlink(missing_ok=True)
    if not table_path.exists():
        ids = sample_ids(feats, c.sample, seed=0)
        rows = {}
        for label, key, mask in CLIPT_VARIANTS:
            model, _ = load_clipt(paths[key])
            model.set_mask(mask)
            sim = similarity(model, feats, ids)
            rows[label] = top_k_accuracy(sim)
            slug = label.split(" (")[0].replace(" ", "-").lower()
            plot_similarity(sim, out / "clipt" / f"similarity-{slug}.png", f"{label}: {c.sample} held-out pairs")
        table_path.write_text(top_k_table(rows) + "\n")
    (extras or _clipt_extras)(exp, out, feats, paths)
    key_path.write_text(digest + "\n")
    return paths


#: The six BabyAISmall tasks, whose goal is the object the agent ends facing (UMAP labels).
GOTO_TASKS = tuple(range(6))


def _clipt_extras(exp: GMGExperiment, out: Path, feats, paths: dict[str, Path]) -> None:
    """UMAP plots (Fig 4.5/4.6) and the task classifier (appendix A.3), each written once."""
    from nlgoals.eval.clipt import embeddings, goal_objects, plot_umap
    from nlgoals.train.clipt import load_clipt

    play = out / "data" / "babyai-play"
    held_out = feats.ids("val")
    goto = held_out[np.isin(feats.task[held_out], GOTO_TASKS)][: exp.clipt.umap_points]
    if len(goto) >= 20:
        types, colors = goal_objects(play, goto)
        for key in ("1p", "2p"):
            png = out / "clipt" / f"umap-{key}.png"
            if not png.exists():
                model, _ = load_clipt(paths[key])
                v, t = embeddings(model, feats, goto)
                plot_umap(v.numpy(), t.numpy(), {"colour": colors, "type": types}, png)
    task_classifier_table(out, feats, paths)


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
            cells = [_fmt(*_mean_se([r[f"{split}_{m}"] for r in runs])) for m in ("visual", "textual")]
            lines.append(f"| {split} | " + " | ".join(cells) + " |")
        md.write_text("\n".join(lines) + "\n")


def _train_policy(exp: GMGExperiment, out: Path, kind: str, seed: int, cc: Path, clipt: dict, progress: bool):
    from nlgoals.models import PolicyConfig
    from nlgoals.train.cbc import CBCTrainConfig, train_cbc

    p = exp.policy
    run_dir = out / "policies" / f"{kind}-s{seed}"
    conditioning = {"rcbc": "reward", "gcbc": "goal", "gcbc_mm": "multimodal"}[kind]
    cfg = CBCTrainConfig(
        data=str(cc),
        out=str(run_dir),
        conditioning=conditioning,
        clipt=None if kind == "rcbc" else str(clipt["1p" if kind == "gcbc_mm" else "2p"]),
        feature_cache=str(out / "features"),
        policy=PolicyConfig(spec_dim=0, hidden_dim=p.hidden_dim),
        tile_size=p.tile_size,
        batch_size=p.batch_size,
        epochs=p.epochs,
        lr=p.lr_rcbc if kind == "rcbc" else p.lr_gcbc,
        lr_schedule=p.lr_schedule,
        seed=seed,
        max_steps=p.max_steps,
        num_workers=p.num_workers,
    )
    ckpt = run_dir / "checkpoint.pt"
    if ckpt.exists():
        saved = torch.load(ckpt, map_location="cpu", weights_only=False)
        if saved["epoch"] >= cfg.epochs or (cfg.max_steps is not None and saved["step"] >= cfg.max_steps):
            # Finished; train_cbc still checks it was this configuration and this CLIPT (or refuses).
            return train_cbc(cfg, progress=False)
    _log(f"training {kind} seed {seed}")
    return train_cbc(cfg, progress=progress)


def _evaluate(exp: GMGExperiment, ckpt: Path, modality: str, env: str, path: Path) -> dict:
    from nlgoals.eval.gmg import GMGEvalConfig, evaluate_checkpoint

    e = exp.eval
    config = GMGEvalConfig(
        confounded=env == "confounded",
        num_rollouts=e.num_rollouts,
        max_steps=e.max_steps,
        reset_every=e.reset_every,
        num_envs=e.num_envs,
        eval_stats="half" if exp.reference_compat else "clip",
    )
    return evaluate_checkpoint(ckpt, modality, config, path)


def _mean_se(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    se = float(a.std(ddof=1) / np.sqrt(len(a))) if len(a) > 1 else float("nan")
    return float(a.mean()), se


def _fmt(m: float, s: float) -> str:
    return f"{m:.3f} ± {s:.3f}" if np.isfinite(s) else f"{m:.3f}"


def results_table(agg: dict) -> str:
    """Markdown: per env, rows of SRG / SR_IG / SR_CG (ours, then the thesis')."""
    lines = []
    for env in ENVS:
        lines += [
            f"**{env} env**",
            "",
            "| policy | SRG | SR_IG | SR_CG | thesis SRG | thesis SR_IG | thesis SR_CG |",
            "|---|---|---|---|---|---|---|",
        ]
        for label in [r[0] for r in ROWS] + ["GCBC random goal"]:
            key = f"{label}|{env}"
            if key not in agg:
                continue
            ours = agg[key]
            thesis = THESIS.get((label, env))
            ref = [_fmt(*t) for t in thesis] if thesis else ["—"] * 3
            cells = [_fmt(*ours[m]) for m in ("srg", "sr_ig", "sr_cg")]
            lines.append(f"| {label} | " + " | ".join(cells + ref) + " |")
        lines.append("")
    return "\n".join(lines)


def plot_results(agg: dict, path: Path) -> None:
    """Grouped bars of SR_IG and SR_CG per policy, one panel per env, standard-error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [r[0] for r in ROWS]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    x = np.arange(len(labels))
    for ax, env in zip(axes, ENVS, strict=True):
        for k, (metric, name) in enumerate((("sr_ig", "intended goal (key)"), ("sr_cg", "confounding goal (red)"))):
            vals = [agg.get(f"{lab}|{env}", {}).get(metric, (np.nan, np.nan)) for lab in labels]
            ax.bar(
                x + (k - 0.5) * 0.38,
                [v[0] for v in vals],
                0.38,
                yerr=[np.nan_to_num(v[1]) for v in vals],
                label=name,
                capsize=3,
            )
        ax.set_xticks(x, labels, rotation=20)
        ax.set_title(f"{env} env")
        ax.set_ylim(0, 1.05)
    axes[0].set_ylabel("success rate")
    axes[1].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reproduce_gmg(exp: GMGExperiment, out: str | Path, *, progress: bool = True) -> Path:
    """Run every stage into ``out``; returns the path of ``results.md``."""
    from nlgoals.features import cached_features

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(dataclasses.asdict(exp), indent=2) + "\n")
    torch.set_num_threads(max(1, torch.get_num_threads()))
    t0 = time.perf_counter()
    timings = {}
    d = exp.data
    play, cc = out / "data" / "babyai-play", out / "data" / "babyai-small"
    _log("generating data")
    _generate(play, "babyai-play", d.play_episodes, d.play_val_episodes, d.seed)
    _generate(cc, "babyai-small", d.cc_episodes, d.cc_val_episodes, d.seed)
    timings["data"] = time.perf_counter() - t0
    backbone = _backbone(exp, out, play, progress)
    ref = backbone.reference()
    timings["backbone"] = time.perf_counter() - t0 - sum(timings.values())
    fs = exp.backbone.frame_size
    play_feats = cached_features(backbone, play, out / "features", frame_size=fs, progress=progress)
    cached_features(backbone, cc, out / "features", frame_size=fs, progress=progress)
    clipt = _clipt_stage(exp, out, play_feats, ref, progress)
    timings["clipt"] = time.perf_counter() - t0 - sum(timings.values())
    evals = out / "eval"
    evals.mkdir(exist_ok=True)
    per_seed: dict[str, list[dict]] = {}
    timings["policies"] = timings["eval"] = 0.0
    # Each policy is evaluated as soon as it is trained, so an interrupted run has results so far.
    for seed in exp.seeds:
        for kind in ("rcbc", "gcbc", "gcbc_mm"):
            t = time.perf_counter()
            ckpt = _train_policy(exp, out, kind, seed, cc, clipt, progress)
            timings["policies"] += time.perf_counter() - t
            t = time.perf_counter()
            rows = [(label, modality) for label, k, modality in ROWS if k == kind]
            if kind == "gcbc" and seed == exp.seeds[0]:
                rows.append(("GCBC random goal", "random"))
            for label, modality in rows:
                for env in ENVS:
                    _log(f"evaluating {label} seed {seed} in the {env} env")
                    path = evals / f"{kind}-s{seed}-{modality}-{env}.json"
                    per_seed.setdefault(f"{label}|{env}", []).append(_evaluate(exp, ckpt, modality, env, path))
            timings["eval"] += time.perf_counter() - t
    agg = {key: {m: _mean_se([r[m] for r in rs]) for m in ("srg", "sr_ig", "sr_cg")} for key, rs in per_seed.items()}
    plot_results(agg, out / "gmg.png")
    md = [
        f"# Goal misgeneralization in BabyAI — `--scale {exp.scale}`",
        "",
        f"Mean ± standard error over training seeds {exp.seeds}; {exp.eval.num_rollouts} rollouts each, "
        f"at most {exp.eval.max_steps} steps, GRU reset every {exp.eval.reset_every}. "
        f"Backbone: {exp.backbone.kind}. SRG = SR_IG - SR_CG.",
        "",
        results_table(agg),
        "CLIPT top-k accuracy on held-out play pairs (thesis Table 4.3):",
        "",
        (out / "clipt" / "top_k.md").read_text(),
        "Task classifier on CLIPT-1P visual embeddings, tested on both modalities (appendix A.3; 3 seeds):",
        "",
        (out / "clipt" / "task_classifier.md").read_text(),
        "Stage times of the last invocation (s; a resumed run skips finished stages): "
        + ", ".join(f"{k} {v:.0f}" for k, v in timings.items()),
        "",
    ]
    (out / "results.md").write_text("\n".join(md))
    (out / "results.json").write_text(
        json.dumps({"aggregate": agg, "per_seed": per_seed, "timings_s": timings}, indent=2, default=str) + "\n"
    )
    _log(f"done in {time.perf_counter() - t0:.0f} s: {out / 'results.md'}")
    return out / "results.md"


def add_arguments(p) -> None:
    """``nlgoals reproduce gmg`` flags."""
    p.add_argument("--scale", choices=SCALES, default="small", help="preset: tiny (CI), small (this CPU), paper (GPU)")
    p.add_argument("--config", default=None, help="a JSON file of fields overriding the preset")
    p.add_argument("--out", default=None, help="output directory (default results/gmg-<scale>)")
    p.add_argument("--seeds", type=int, nargs="+", default=None, help="training seeds (preset: 1 2 3)")
    p.add_argument("--reference-compat", action="store_true", help="reproduce the reference's deviations (spec §8)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(run=_run)


def _run(args) -> int:
    overrides = {}
    if args.seeds:
        overrides["seeds"] = args.seeds
    if args.reference_compat:
        overrides["reference_compat"] = True
    exp = load_experiment(args.scale, args.config, overrides)
    out = args.out or f"results/gmg-{args.scale}"
    path = reproduce_gmg(exp, out, progress=not args.no_progress)
    print(path.read_text())
    return 0
