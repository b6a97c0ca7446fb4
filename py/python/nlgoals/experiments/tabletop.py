"""``nlgoals reproduce tabletop``: the thesis' CALVIN experiment (§4.1) on our tabletop, end to end.

Stages (each skipped when its output exists, so an interrupted run resumes where it stopped):

1. data: ``tabletop-play`` (GCBC) and ``tabletop-lang`` (CLIPT; its held-out windows give the
   evaluation's start states), static camera only;
2. the embedded backbone, pre-trained on (last frame, instruction) pairs of the language windows
   (or an OpenCLIP model);
3. CLIPT 1P and 2P, plus the single-phase and random-pair controls, on the windows' first/last
   frames and instructions; top-k table and similarity matrices (thesis Table 4.3, Fig 4.2,
   including the masked ablation) and the task classifier (appendix A.3);
4. GCBC with the DLML actor on play windows, visual goals through CLIPT-2P;
5. the single-task evaluation (thesis Table 4.4): textual and visual goals with a GRU reset every
   28 steps and never (NCR), CLIPT-1P textual goals, and random goals; then CALVIN's 5-task chains;
6. ``results.md`` (ours beside the thesis), ``results.json`` (identical for the same command and
   seed), ``timings.json``, ``per-task.png`` and the config.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

import nlgoals_rs
from nlgoals.backbones.embedded import EmbeddedConfig
from nlgoals.config import extend, load_preset
from nlgoals.eval.phrasings import tabletop_phrasing_touches, word_knowledge, word_knowledge_table
from nlgoals.eval.tabletop import ChainEvalConfig, TabletopProtocol
from nlgoals.experiments.stages import (
    CLIPT_VARIANTS,
    SCALES,
    BackboneConfig,
    CLIPTChecks,
    backbone_stage,
    clipt_stage,
    generate_dataset,
    log,
    reference_clipt,
    start_run,
    task_classifier_table,
)
from nlgoals.rewording import load_split
from nlgoals.train.backbone import PretrainHyperparams
from nlgoals.train.clipt import CLIPTHyperparams
from nlgoals.train.tabletop import TabletopGCBCHyperparams


@dataclass
class TabletopDataConfig:
    """Dataset sizes (CALVIN D: ~660k play frames; 5,124 + 1,011 language windows)."""

    play_episodes: int = 600
    play_val_episodes: int = 60
    #: Actions per play episode.
    play_steps: int = 1000
    lang_episodes: int = 5124
    lang_val_episodes: int = 1011
    seed: int = 0


@dataclass
class TabletopExperiment:
    """The whole experiment; ``--scale`` picks a packaged preset of these fields. Each stage's
    part is that stage's own configuration: ``backbone.pretrain`` is ``PretrainHyperparams``,
    ``clipt`` ``CLIPTHyperparams``, ``train`` ``TabletopGCBCHyperparams`` (thesis: GRU 2048, 224
    px, batch 16, 10 epochs, Adam 5e-5, windows 16-32), ``eval`` ``TabletopProtocol`` (thesis: 100
    starts per task, 240 steps, reset every 28) and ``chains`` ``ChainEvalConfig`` (CALVIN: 1000
    chains of 5 tasks, 360 steps each; 0 chains skips them)."""

    scale: str = "paper"
    data: TabletopDataConfig = field(default_factory=TabletopDataConfig)
    backbone: BackboneConfig = field(
        default_factory=lambda: BackboneConfig(
            pretrain=PretrainHyperparams(epochs=8, model=EmbeddedConfig(words="tabletop"))
        )
    )
    clipt: CLIPTHyperparams = field(default_factory=lambda: CLIPTHyperparams(train_subset=None))
    clipt_checks: CLIPTChecks = field(default_factory=CLIPTChecks)
    train: TabletopGCBCHyperparams = field(default_factory=TabletopGCBCHyperparams)
    eval: TabletopProtocol = field(default_factory=TabletopProtocol)
    chains: ChainEvalConfig = field(default_factory=ChainEvalConfig)
    seed: int = 1
    #: CLIPT as the reference code had it (un-exponentiated clamped temperature, [text ; start]).
    reference_compat: bool = False


def load_experiment(scale: str, config_file: str | None = None, overrides: dict | None = None) -> TabletopExperiment:
    """The preset for ``scale``, then ``config_file`` and ``overrides`` on top."""
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
    exp = load_preset(TabletopExperiment, f"tabletop-{scale}", config_file, overrides)
    return dataclasses.replace(exp, clipt=reference_clipt(exp.clipt, exp.reference_compat))


#: Thesis Table 4.4 (mean, median, min, max, std err across the 34 tasks), one seed.
THESIS = {
    "Text. SR (ref)": (0.41, 0.27, 0.05, 0.97, 0.05),
    "Vis. SR (ref)": (0.36, 0.32, 0.08, 0.79, 0.04),
    "Text. SR (NCR)": (0.28, 0.15, 0.04, 0.92, 0.04),
    "Vis. SR (NCR)": (0.25, 0.15, 0.01, 0.82, 0.04),
    "Text. SR (CLIPT-1P)": (0.16, 0.14, 0.00, 0.69, 0.03),
    # §4.1.3: "the mean and median success rate drop to 0.09 and 0.04" with random goals.
    "Random goal": (0.09, 0.04, None, None, None),
}

#: (label, modality, GRU reset period or None for the preset's, CLIPT to use: "2p" (the policy's) or
#: "1p", textual goals' phrasing: a name of ``nlgoals.eval.phrasings.PHRASINGS``).
ROWS = (
    ("Text. SR (ref)", "textual", None, "2p", "held_out"),
    ("Vis. SR (ref)", "visual", None, "2p", "held_out"),
    ("Text. SR (NCR)", "textual", 0, "2p", "held_out"),
    ("Vis. SR (NCR)", "visual", 0, "2p", "held_out"),
    ("Text. SR (CLIPT-1P)", "textual", None, "1p", "held_out"),
    ("Text. SR (unseen words)", "textual", None, "2p", "unseen"),
    # The declared word split's held-out words (configs/words/tabletop.json), all parts, then each.
    ("Text. SR (held-out words)", "textual", None, "2p", "held_out_words:all"),
    ("Text. SR (held-out object word)", "textual", None, "2p", "held_out_words:object"),
    ("Text. SR (held-out colour word)", "textual", None, "2p", "held_out_words:colour"),
    ("Text. SR (held-out verb)", "textual", None, "2p", "held_out_words:verb"),
    ("Text. SR (held-out frame)", "textual", None, "2p", "held_out_words:frame"),
    ("Random goal", "random", None, "2p", "held_out"),
)

#: The articulated tasks, the easy ones (LED, bulb, drawer, slider), tabled on their own.
EASY_TASKS = (
    "turn_on_led",
    "turn_off_led",
    "turn_on_lightbulb",
    "turn_off_lightbulb",
    "open_drawer",
    "close_drawer",
    "move_slider_left",
    "move_slider_right",
)


def _goal_pairs(exp: TabletopExperiment, lang: Path) -> dict:
    """The backbone's pre-training batches: the language windows' (last frame, instruction)."""
    from nlgoals.data.tabletop import PairBatches, goal_pairs

    b = exp.backbone
    return {
        "train": PairBatches(*goal_pairs(lang, "train", b.frame_size), b.pretrain.batch_size, seed=exp.seed),
        "val": PairBatches(*goal_pairs(lang, "val", b.frame_size), b.pretrain.batch_size, seed=None),
    }


def _train_gcbc(exp: TabletopExperiment, out: Path, play: Path, lang: Path, clipt: Path, progress: bool) -> Path:
    from nlgoals.train.tabletop import TabletopGCBCConfig, train_tabletop_gcbc

    config = extend(
        TabletopGCBCConfig,
        exp.train,
        data=str(play),
        clipt=str(clipt),
        out=str(out / "gcbc"),
        seed=exp.seed,
        cache=str(out / "cache"),
        lang_data=str(lang) if exp.train.text_goals > 0 else None,
    )
    goals = "visual goals" if exp.train.text_goals == 0 else f"visual and {exp.train.text_goals:.0%} textual goals"
    log(f"training GCBC (DLML actor, {goals} through CLIPT-2P)")
    return train_tabletop_gcbc(config, progress=progress)


def _tasks_touched(tasks: list | None, phrasing: str) -> list | None:
    """The tasks (None: all) whose held-out instruction ``phrasing`` rewords: a row that rewords
    one part runs only where the instruction has that part (a colour row skips the drawer)."""
    every = list(tasks or nlgoals_rs.tabletop_tasks())
    touched = [t for t in every if tabletop_phrasing_touches(phrasing, t)]
    return tasks if touched == every else touched


def _fmt(v) -> str:
    return "—" if v is None or not np.isfinite(v) else f"{v:.2f}"


def results_table(summaries: dict[str, dict]) -> str:
    """Markdown: thesis Table 4.4's rows, ours then the thesis'."""
    stats = ("mean", "median", "min", "max", "std_err")
    lines = [
        "| | mean | median | min | max | std err | thesis: mean | median | min | max | std err |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, s in summaries.items():
        ours = [_fmt(s[k]) for k in stats]
        ref = [_fmt(v) for v in THESIS.get(label, (None,) * 5)]
        lines.append(f"| {label} | " + " | ".join(ours + ref) + " |")
    return "\n".join(lines) + "\n"


def easy_table(results: dict[str, dict]) -> str:
    """Markdown: the articulated tasks' success per evaluated row."""
    labels = list(results)
    lines = ["| task | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for task in EASY_TASKS:
        cells = [_fmt(results[lab]["per_task"].get(task, {}).get("success_rate")) for lab in labels]
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def pooled(result: dict, tasks) -> tuple[float, int]:
    """(success rate, rollouts) of an evaluation pooled over ``tasks`` (those it evaluated)."""
    rows = [result["per_task"][t] for t in tasks if t in result["per_task"]]
    n = sum(r["rollouts"] for r in rows)
    wins = sum(r["success_rate"] * r["rollouts"] for r in rows)
    return (wins / n if n else float("nan")), n


def control_margins(results: dict[str, dict]) -> dict[str, dict]:
    """Each textual row against the random-goal control and the visual goals, over the articulated
    tasks and over all tasks: pooled success rates, the margin over the control in standard errors
    (of the difference of two proportions) and the ratio to the visual row of the same resets."""
    out = {}
    everything = list(nlgoals_rs.tabletop_tasks())
    for label in results:
        if not label.startswith("Text."):
            continue
        visual = "Vis. SR (NCR)" if "NCR" in label else "Vis. SR (ref)"
        # The textual row in training words on the same starts: what rewording costs.
        trained = "Text. SR (NCR)" if "NCR" in label else "Text. SR (ref)"
        row = {}
        for scope, tasks in (("articulated", EASY_TASKS), ("all", everything)):
            tasks = [t for t in tasks if t in results[label]["per_task"]]  # a colour row has fewer
            if not tasks:
                continue
            p, n = pooled(results[label], tasks)
            q, m = pooled(results["Random goal"], tasks)
            v, _ = pooled(results[visual], tasks)
            w, _ = pooled(results[trained], tasks)
            se = float(np.sqrt(p * (1 - p) / n + q * (1 - q) / m)) if n and m else float("nan")
            row[scope] = {
                "tasks": len(tasks),
                "text": p,
                "random": q,
                "visual": v,
                "margin_se": (p - q) / se if se > 0 else float("nan"),
                "vs_visual": p / v if v > 0 else float("nan"),
                "vs_training_words": p / w if w > 0 else float("nan"),
            }
        out[label] = row
    return out


def margins_table(controls: dict[str, dict]) -> str:
    """Markdown of ``control_margins``."""
    lines = [
        "| row | tasks | textual | random goal | (text − random) / SE | visual | textual / visual "
        "| textual / textual in the held-out instruction's words |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, row in controls.items():
        for scope, r in row.items():
            cells = [f"{r['text']:.3f}", f"{r['random']:.3f}", f"{r['margin_se']:.1f}", f"{r['visual']:.3f}"]
            cells += [f"{r['vs_visual']:.2f}", f"{r['vs_training_words']:.2f}"]
            lines.append(f"| {label} | {scope} ({r['tasks']}) | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def chains_table(chains: dict) -> str:
    """Markdown: success for 1..5 tasks in a row and the average length."""
    head = "| | 1 | 2 | 3 | 4 | 5 | avg. length |\n|---|---|---|---|---|---|---|\n"
    row = " | ".join(f"{chains['in_a_row'][str(i)]:.3f}" for i in range(1, 6))
    return head + f"| GCBC, textual goals | {row} | {chains['average_length']:.2f} |\n"


def reproduce_tabletop(exp: TabletopExperiment, out: str | Path, *, progress: bool = True) -> Path:
    """Run every stage into ``out``; returns the path of ``results.md``."""
    from nlgoals.data.tabletop import window_features
    from nlgoals.eval.tabletop import (
        TabletopEvalConfig,
        evaluate_chains,
        evaluate_tabletop,
        plot_per_task,
    )

    out = Path(out)
    start_run(out, exp)
    t0 = time.perf_counter()
    timings: dict[str, float] = {}

    def lap(name: str) -> None:
        timings[name] = time.perf_counter() - t0 - sum(timings.values())

    d = exp.data
    play, lang = out / "data" / "tabletop-play", out / "data" / "tabletop-lang"
    log("generating data")
    cams = ("--cameras", "rgb_static")
    generate_dataset(
        play, "tabletop-play", d.play_episodes, d.play_val_episodes, d.seed, (*cams, "--steps", str(d.play_steps))
    )
    generate_dataset(lang, "tabletop-lang", d.lang_episodes, d.lang_val_episodes, d.seed, cams)
    lap("data")
    backbone = backbone_stage(exp, out, lang, progress, words="tabletop", pairs=lambda: _goal_pairs(exp, lang))
    lap("backbone")
    knowledge = word_knowledge(backbone.encode_text, "tabletop")
    feats = window_features(backbone, lang, out / "features", frame_size=exp.backbone.frame_size, progress=progress)
    clipt = clipt_stage(exp, out, feats, backbone, progress, extras=_clipt_extras, world="tabletop")
    lap("clipt")
    ckpt = _train_gcbc(exp, out, play, lang, clipt["2p"], progress)
    lap("gcbc")
    e = exp.eval
    results = {}
    for label, modality, reset, which, phrasing in ROWS:
        log(f"evaluating: {label}")
        config = extend(
            TabletopEvalConfig,
            e,
            data=str(lang),
            modality=modality,
            reset_every=e.reset_every if reset is None else reset,
            clipt=str(clipt["1p"]) if which == "1p" else None,
            phrasing=phrasing,
            tasks=_tasks_touched(e.tasks, phrasing),
        )
        slug = label.lower().replace(". ", "-").replace(" ", "-").replace("(", "").replace(")", "")
        results[label] = evaluate_tabletop(ckpt, config, out / "eval" / f"{slug}.json", progress=progress)
    lap("eval")
    chains = None
    if exp.chains.num_sequences > 0:
        log(f"evaluating {exp.chains.num_sequences} long-horizon chains")
        chains = evaluate_chains(ckpt, exp.chains, out / "eval" / "chains.json", progress=progress)
    lap("chains")
    plot_per_task({k: results[k] for k in ("Text. SR (ref)", "Vis. SR (ref)", "Random goal")}, out / "per-task.png")
    summaries = {label: r["summary"] for label, r in results.items()}
    alignment = json.loads((out / "clipt" / "text_goals.json").read_text())
    controls = control_margins(results)
    gcbc_log = json.loads((out / "gcbc" / "config.json").read_text())
    md = [
        f"# GCBC on the tabletop (thesis §4.1) — `--scale {exp.scale}`",
        "",
        f"{e.num_rollouts} start states per task from held-out language windows (fewer where a task has fewer), "
        f"at most {e.max_steps} steps, GRU reset every {e.reset_every} steps (NCR: never). "
        f"Backbone: {exp.backbone.label} at {exp.backbone.frame_size} px; CLIPT-2P alignment weight "
        f"{exp.clipt.align:g}; policy frames "
        f"{gcbc_log['frame_size']} px, GRU {exp.train.policy.hidden_dim}. Statistics across tasks "
        f"(thesis Table 4.4; one training seed, as in the thesis).",
        "",
        results_table(summaries),
        "The articulated tasks (success rate per row):",
        "",
        easy_table(results),
        "Textual goals against the random-goal control and the visual goals (pooled rollouts; "
        "standard errors of the difference of two proportions):",
        "",
        margins_table(controls),
        "Where CLIPT-2P puts textual goals, on the held-out language windows (the instruction each "
        "textual goal is made from):",
        "",
        alignment_table(alignment),
        "What the backbone's text side knows of the word split's words (each substitute's nearest "
        "expression of its part, bare phrases):",
        "",
        word_knowledge_table(knowledge),
    ]
    if chains is not None:
        md += [
            f"Long-horizon chains (CALVIN's protocol, {exp.chains.num_sequences} chains, "
            f"{exp.chains.max_steps} steps per task):",
            "",
            chains_table(chains),
        ]
    md += [
        "CLIPT top-k accuracy on held-out language windows (thesis Table 4.3):",
        "",
        (out / "clipt" / "top_k.md").read_text(),
        "The same pairs, counting a hit when a trajectory of the instruction's task is among the k nearest "
        "(many held-out windows share a task, so exact-episode retrieval undercounts what a goal needs):",
        "",
        (out / "clipt" / "task_top_k.md").read_text(),
        "Task classifier on CLIPT-1P visual embeddings, tested on both modalities (appendix A.3; 3 seeds):",
        "",
        (out / "clipt" / "task_classifier.md").read_text(),
        "Stage times of the last invocation (s; a resumed run skips finished stages): "
        + ", ".join(f"{k} {v:.0f}" for k, v in timings.items()),
        "",
    ]
    (out / "results.md").write_text("\n".join(md))
    (out / "results.json").write_text(
        json.dumps(
            {
                "summary": summaries,
                "per_task": {k: r["per_task"] for k, r in results.items()},
                "controls": controls,
                "text_goal_alignment": alignment,
                "chains": None if chains is None else {k: chains[k] for k in ("in_a_row", "average_length")},
                # The declared word split the held-out-word rows and any augmentation drew from.
                "word_split": load_split("tabletop").record(),
                "word_knowledge": knowledge,
            },
            indent=2,
        )
        + "\n"
    )
    # Times vary run to run; results.json holds only what the same command and seed repeat.
    (out / "timings.json").write_text(json.dumps(timings, indent=2) + "\n")
    log(f"done in {time.perf_counter() - t0:.0f} s: {out / 'results.md'}")
    return out / "results.md"


#: Where a textual goal's instruction comes from, for ``text_goal_alignment``: label -> phrasing
#: (None: each window's own annotation, a training phrasing).
ALIGNMENT_PHRASINGS = (
    ("own annotation (training phrasing)", None),
    ("held-out", "held_out"),
    ("unseen words", "unseen"),
)


@torch.no_grad()
def text_goal_alignment(clipt_path: Path, feats, tasks: list[str]) -> dict[str, dict[str, float]]:
    """How close CLIPT-2P puts textual goals to visual ones on the held-out language windows, for
    each instruction source of ``ALIGNMENT_PHRASINGS``: ``cos`` (mean cosine of a window's textual
    goal with its own visual goal) and ``task_top1`` (share whose nearest visual goal among those
    windows is of the same task). ``tasks`` names ``feats.task``'s indices."""
    from torch.nn import functional

    from nlgoals.backbones import load_backbone
    from nlgoals.eval.phrasings import instruction_for
    from nlgoals.train.clipt import load_clipt

    model, ck = load_clipt(clipt_path)
    backbone = load_backbone(ck["backbone"])
    ids = feats.ids("val")
    start, end = feats.torch("start", ids), feats.torch("end", ids)
    visual = functional.normalize(model.visual(start, end), dim=-1)
    task = feats.task[ids]
    out = {}
    for label, phrasing in ALIGNMENT_PHRASINGS:
        if phrasing is None:
            text = feats.torch("text", ids)
        else:
            say = instruction_for(phrasing)
            table = {t: backbone.encode_text([say(tasks[t])])[0].float() for t in sorted(set(task.tolist()))}
            text = torch.stack([table[int(t)] for t in task])
        textual = functional.normalize(model.textual(text, start), dim=-1)
        nearest = (textual @ visual.T).argmax(dim=1).numpy()
        out[label] = {
            "cos": float((textual * visual).sum(-1).mean()),
            "task_top1": float((task[nearest] == task).mean()),
        }
    return out


def alignment_table(rows: dict[str, dict[str, float]]) -> str:
    """Markdown of ``text_goal_alignment``."""
    lines = ["| instruction | cos(textual, own visual goal) | nearest visual goal of its task |", "|---|---|---|"]
    lines += [f"| {label} | {r['cos']:.3f} | {r['task_top1']:.3f} |" for label, r in rows.items()]
    return "\n".join(lines) + "\n"


def _clipt_extras(exp: TabletopExperiment, out: Path, feats, paths: dict[str, Path]) -> None:
    """The task classifier, ``clipt/task_top_k.md`` (task-level retrieval) and
    ``clipt/text_goals.json`` (``text_goal_alignment``), each written once."""
    from nlgoals.data.tabletop import open_dataset
    from nlgoals.eval.clipt import sample_ids, similarity, task_top_k, top_k_table
    from nlgoals.train.clipt import load_clipt

    task_classifier_table(out, feats, paths)
    aligned = out / "clipt" / "text_goals.json"
    if not aligned.exists():
        tasks = list(open_dataset(out / "data" / "tabletop-lang", "lang").tasks)
        rows = text_goal_alignment(paths["2p"], feats, tasks)
        aligned.write_text(json.dumps(rows, indent=2) + "\n")
    md = out / "clipt" / "task_top_k.md"
    if not md.exists():
        ids = sample_ids(feats, exp.clipt_checks.sample, seed=0)
        rows = {}
        for label, key, mask in CLIPT_VARIANTS:
            model, _ = load_clipt(paths[key])
            model.set_mask(mask)
            rows[label] = task_top_k(similarity(model, feats, ids), feats.task[ids])
        md.write_text(top_k_table(rows) + "\n")


def add_arguments(p) -> None:
    """``nlgoals reproduce tabletop`` flags."""
    p.add_argument("--scale", choices=SCALES, default="small", help="preset: tiny (CI), small (this CPU), paper (GPU)")
    p.add_argument("--config", default=None, help="a JSON file of fields overriding the preset")
    p.add_argument("--out", default=None, help="output directory (default results/tabletop-<scale>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(run=_run)


def _run(args) -> int:
    exp = load_experiment(args.scale, args.config)
    torch.set_num_threads(max(1, torch.get_num_threads()))
    path = reproduce_tabletop(exp, args.out or f"results/tabletop-{args.scale}", progress=not args.no_progress)
    print(path.read_text())
    return 0
