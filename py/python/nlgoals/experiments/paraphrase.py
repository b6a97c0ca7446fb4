"""``nlgoals reproduce paraphrase``: CLIPT on paraphrased BabyAI instructions (thesis §4.3.2, Fig 4.6,
Table 4.8), beside CLIPT on the plain missions, from one command.

The thesis widens its instructions' variance by synonym substitution ("go to the red ball" ->
"navigate to the scarlet sphere"), retrains CLIPT and looks at CLIPT-1P's UMAP again. Here, on the
GMG preset's play data and backbone settings (``--scale`` picks ``gmg-<scale>``):

1. data: ``babyai-play`` generated with ``--paraphrase`` (each episode stores its mission and a
   paraphrase of it, seeded per episode);
2. one backbone for both runs, pre-trained on the paraphrased text (so an embedded text side has
   seen every synonym; a ``minilm`` one is frozen and knew them already);
3. CLIPT 1P and 2P trained on the missions and, separately, on the paraphrases;
4. top-k retrieval (thesis Table 4.3's) of held-out episodes for each CLIPT, scored with the
   missions and with the paraphrases: the plain run scored on paraphrases is the unseen-phrasing
   test, the paraphrased run on missions its converse;
5. UMAP plots of both runs' 1P and 2P embeddings (``umap-paraphrase-1p.png`` is Fig 4.6);
   ``results.md`` and ``results.json`` (identical for the same command and seed).

Each stage is skipped when its output exists, so an interrupted run resumes.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from nlgoals.config import extend
from nlgoals.experiments.gmg import GOTO_TASKS, GMGExperiment, load_experiment
from nlgoals.experiments.stages import SCALES, backbone_stage, generate_dataset, log, start_run

#: The instruction sources CLIPT is trained and scored on (the dataset's ``text`` field).
SOURCES = ("mission", "paraphrase")
#: Thesis Table 4.8 has no top-k; its Fig 4.6 is the UMAP of CLIPT-1P trained on paraphrases.
PHASES = ("1p", "2p")


def _train(exp: GMGExperiment, out: Path, feats, ref: dict, source: str, progress: bool) -> dict[str, Path]:
    from nlgoals.train.clipt import CLIPTTrainConfig, train_clipt

    paths: dict[str, Path] = {}
    for phase in PHASES:
        log(f"CLIPT {phase} on {source}s")
        cfg = extend(
            CLIPTTrainConfig,
            exp.clipt,
            align=exp.clipt.align if phase == "2p" else 0.0,
            out=str(out / f"clipt-{source}" / phase),
            phase=phase,
            init=str(paths["1p"]) if phase == "2p" else None,
            augment=0.0,  # the experiment compares training on missions with training on paraphrases
        )
        paths[phase] = train_clipt(cfg, feats, ref, progress=progress)
    return paths


def top_k_rows(clipts: dict, feats_by_source: dict, ids: np.ndarray) -> dict[str, dict[int, float]]:
    """Top-k of held-out episodes ``ids`` for every (trained on, phase, scored on) combination."""
    from nlgoals.eval.clipt import similarity, top_k_accuracy
    from nlgoals.train.clipt import load_clipt

    rows = {}
    for trained, paths in clipts.items():
        for phase, path in paths.items():
            model, _ = load_clipt(path)
            for scored, feats in feats_by_source.items():
                label = f"CLIPT-{phase.upper()} on {trained}s, scored with {scored}s"
                rows[label] = top_k_accuracy(similarity(model, feats, ids))
    return rows


def reproduce_paraphrase(exp: GMGExperiment, out: str | Path, *, progress: bool = True) -> Path:
    """Run every stage into ``out``; returns the path of ``results.md``."""
    from nlgoals.data import cached_features
    from nlgoals.eval.clipt import embeddings, goal_objects, plot_umap, sample_ids, top_k_table

    out = Path(out)
    start_run(out, exp)
    t0 = time.perf_counter()
    d = exp.data
    play = out / "data" / "babyai-play-paraphrased"
    log("generating paraphrased play data")
    generate_dataset(play, "babyai-play", d.play_episodes, d.play_val_episodes, d.seed, ("--paraphrase",))
    # The thesis' paraphrases, stored with the data, are this experiment's only rewording.
    pretrain = dataclasses.replace(exp.backbone.pretrain, text="paraphrase", augment=0.0)
    exp = dataclasses.replace(exp, backbone=dataclasses.replace(exp.backbone, pretrain=pretrain))
    backbone = backbone_stage(exp, out, play, progress)
    fs = exp.backbone.frame_size
    feats = {
        s: cached_features(backbone, play, out / "features", frame_size=fs, text=s, progress=progress) for s in SOURCES
    }
    ref = backbone.reference()
    clipts = {s: _train(exp, out, feats[s], ref, s, progress) for s in SOURCES}
    ids = sample_ids(feats["mission"], exp.clipt_checks.sample, seed=0)
    rows = top_k_rows(clipts, feats, ids)
    held_out = feats["mission"].ids("val")
    goto = held_out[np.isin(feats["mission"].task[held_out], GOTO_TASKS)][: exp.clipt_checks.umap_points]
    from nlgoals.train.clipt import load_clipt

    if len(goto) >= 20:
        types, colors = goal_objects(play, goto)
        for s in SOURCES:
            for phase in PHASES:
                png = out / f"umap-{s}-{phase}.png"
                if not png.exists():
                    model, _ = load_clipt(clipts[s][phase])
                    v, t = embeddings(model, feats[s], goto)
                    plot_umap(v.numpy(), t.numpy(), {"colour": colors, "type": types}, png)
    examples = _examples(play, 8)
    md = [
        f"# CLIPT on paraphrased BabyAI instructions (thesis §4.3.2, Fig 4.6) — `--scale {exp.scale}`",
        "",
        f"{d.play_episodes} + {d.play_val_episodes} play episodes with paraphrased missions; backbone "
        f"{exp.backbone.kind} ({exp.backbone.text} text side), pre-trained on the paraphrases. Top-k retrieval of "
        f"{len(ids)} held-out episodes (exact episode, thesis Table 4.3's):",
        "",
        top_k_table(rows),
        "",
        "Examples of the paraphrases (mission -> paraphrase):",
        "",
        *[f"- {m} -> {p}" for m, p in examples],
        "",
        "UMAP of CLIPT-1P trained on paraphrases (thesis Fig 4.6): `umap-paraphrase-1p.png`; on missions: "
        "`umap-mission-1p.png` (Fig 4.5's); 2P beside them.",
        "",
    ]
    (out / "results.md").write_text("\n".join(md))
    (out / "results.json").write_text(
        json.dumps({"top_k": {k: {str(kk): v for kk, v in r.items()} for k, r in rows.items()}}, indent=2) + "\n"
    )
    log(f"done in {time.perf_counter() - t0:.0f} s: {out / 'results.md'}")
    return out / "results.md"


def _examples(play: Path, n: int) -> list[tuple[str, str]]:
    """(mission, paraphrase) of the first ``n`` training episodes whose paraphrase differs."""
    import nlgoals_rs

    ds = nlgoals_rs.Dataset(play)
    out = []
    for i in range(min(len(ds), 200)):
        ep = ds[i]
        if ep["paraphrase"] != ep["mission"]:
            out.append((ep["mission"], ep["paraphrase"]))
        if len(out) == n:
            break
    return out


def add_arguments(p) -> None:
    """``nlgoals reproduce paraphrase`` flags."""
    p.add_argument("--scale", choices=SCALES, default="small", help="the GMG preset whose data and CLIPT it uses")
    p.add_argument("--config", default=None, help="a JSON file of GMG-experiment fields overriding the preset")
    p.add_argument("--out", default=None, help="output directory (default results/paraphrase-<scale>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(run=_run)


def _run(args) -> int:
    exp = load_experiment(args.scale, args.config)
    torch.set_num_threads(max(1, exp.threads))
    path = reproduce_paraphrase(exp, args.out or f"results/paraphrase-{args.scale}", progress=not args.no_progress)
    print(path.read_text())
    return 0
