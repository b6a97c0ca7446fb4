"""``nlgoals reproduce gmg``: the thesis' BabyAI goal-misgeneralization experiment end to end.

Stages (each skipped when its output exists, so an interrupted run resumes where it stopped):

1. data: ``babyai-play`` (CLIPT, backbone) and ``babyai-small`` (keys always red; the policies);
2. the embedded backbone, pre-trained on the play data (or an OpenCLIP model);
3. CLIPT 1P and 2P, plus the single-phase and random-pair controls; their top-k table and
   similarity matrices (thesis Table 4.3, Fig 4.2);
4. RCBC, GCBC (CLIPT-2P, visual goals) and multimodal GCBC (CLIPT-1P) for every training seed;
5. the evaluation of each (``nlgoals.eval.gmg``): the confounded env of all six training tasks,
   each told its own goal (the training distribution, the task-following matrix), the GMG test in
   the decorrelated env of the intended goal (and of the inverted one), the controls (another
   task's goal; GCBC: random goals at the trained norm), and beside them the baselines that say
   what the figures mean (a uniform random policy, two scripted goal-blind policies, the bot);
   every policy's held-out validation (true, swapped and zero goals) and a perception probe;
6. ``results.md`` (Table 4.6/4.7 shape, mean +- standard error over seeds, thesis numbers beside
   ours, and the diagnostics), ``results.json`` (the same figures; identical for the same
   command and seeds), ``timings.json``, ``gmg.png`` and the configuration used.

The confound (``GMGExperiment.confound``) and the intended goal (``intended``: the attribute of its
first pair the instruction names) are declared once and reach the training data, the decorrelated
env and the scorer.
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
from nlgoals.atomic import write_atomically
from nlgoals.checkpoint import read_checkpoint
from nlgoals.config import extend, load_preset
from nlgoals.eval.confound import INTENDED, THESIS_PAIRS, Confound
from nlgoals.eval.gmg import GMGEvalConfig, RolloutProtocol, Suite
from nlgoals.eval.phrasings import word_knowledge, word_knowledge_table
from nlgoals.experiments.gmg_tables import (
    ambiguous_colour_table,
    following_table,
    gmg_table,
    mean_se,
    probe_table,
    rewording_examples,
    rewording_table,
    task_matrix,
    training_table,
    validation_table,
)
from nlgoals.experiments.stages import (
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
from nlgoals.models.policy import PolicyConfig
from nlgoals.rewording import load_split
from nlgoals.train.babyai import CBCHyperparams
from nlgoals.train.clipt import CLIPTHyperparams


@dataclass
class DataConfig:
    """Dataset sizes (the thesis: 700,000 + 40,000 each)."""

    play_episodes: int = 700_000
    play_val_episodes: int = 40_000
    cc_episodes: int = 700_000
    cc_val_episodes: int = 40_000
    seed: int = 0


def _thesis_policy() -> CBCHyperparams:
    """The thesis' GCBC/RCBC training: GRU 2048, 224 px frames (tiles of 28 px), batch 64, 10
    epochs, Adam 5e-5 (RCBC: ``rcbc_lr``)."""
    return CBCHyperparams(policy=PolicyConfig(spec_dim=0, hidden_dim=2048), tile_size=28, lr=5e-5)


@dataclass
class GMGExperiment:
    """The whole experiment; ``--scale`` picks a packaged preset of these fields. Each stage's
    part is that stage's own configuration, so its fields are named and documented once:
    ``backbone.pretrain`` is ``PretrainHyperparams``, ``clipt`` ``CLIPTHyperparams``, ``train``
    ``CBCHyperparams`` (the network under ``train.policy``) and ``eval`` ``RolloutProtocol``."""

    scale: str = "paper"
    data: DataConfig = field(default_factory=DataConfig)
    backbone: BackboneConfig = field(default_factory=BackboneConfig)
    clipt: CLIPTHyperparams = field(default_factory=CLIPTHyperparams)
    clipt_checks: CLIPTChecks = field(default_factory=CLIPTChecks)
    #: How every policy is trained (``lr`` is GCBC's; RCBC's is ``rcbc_lr``).
    train: CBCHyperparams = field(default_factory=_thesis_policy)
    #: RCBC's learning rate (the reference's 5e-4; the thesis says the same as GCBC's).
    rcbc_lr: float = 5e-4
    #: The evaluation protocol of every env (thesis: 1000 rollouts, 100 steps, reset every 7).
    eval: RolloutProtocol = field(default_factory=RolloutProtocol)
    #: Also run the GMG test with the inverted intended goal (thesis §4.3.1: "go to the red object",
    #: the key the confound).
    inversion: bool = True
    #: Held-out episodes of the perception probe.
    probe_episodes: int = 600
    #: What the textual rows are also told, in every training task's confounded env and the GMG
    #: test's decorrelated env (``nlgoals.eval.phrasings.babyai_rewording``): the held-out words of
    #: the declared split (``configs/words/babyai.json``), all parts and each alone, and the
    #: training side's (what paraphrase augmentation shows), and the colour told as each ambiguous
    #: colour name of the split (the ambiguous-colour test, thesis §4.3.3).
    rewordings: list = field(
        default_factory=lambda: [
            "held_out:all",
            "held_out:object",
            "held_out:colour",
            "held_out:verb",
            "held_out:frame",
            "train_words",
            *(f"colour_word:{w}" for ws in load_split("babyai").ambiguous.values() for w in ws),
        ]
    )
    seeds: list = field(default_factory=lambda: [1, 2, 3])
    #: The spurious correlation of the training data, (type, colour) pairs (thesis: keys are red).
    confound: list = field(default_factory=lambda: [list(p) for p in THESIS_PAIRS])
    #: Which attribute of the first pair the intended goal names: "type" ("go to the key", the
    #: thesis) or "colour" ("go to the red object", the inversion of §4.3.1).
    intended: str = "type"
    #: Torch's intra-op threads (fixed, so runs repeat bit for bit on a machine).
    threads: int = 2
    #: Reproduce the reference's deviations (spec §8): un-exponentiated clamped temperature, the
    #: [text ; start] head input, 0.5/0.5 eval normalisation, 50 steps with resets every 6, RCBC lr
    #: 5e-4, greedy actions, and the thesis' policy network (no tiles, FiLM, sphere or chunks).
    reference_compat: bool = False


def load_experiment(scale: str, config_file: str | None = None, overrides: dict | None = None) -> GMGExperiment:
    """The preset for ``scale``, then ``config_file`` and ``overrides`` on top."""
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
    exp = load_preset(GMGExperiment, f"gmg-{scale}", config_file, overrides)
    if exp.reference_compat:
        t = exp.train
        exp = dataclasses.replace(
            exp,
            clipt=reference_clipt(exp.clipt, True),
            eval=dataclasses.replace(exp.eval, max_steps=50, reset_every=6, actions="argmax", eval_stats="half"),
            rcbc_lr=5e-4,
            train=dataclasses.replace(
                t,
                policy=dataclasses.replace(t.policy, encoder="thesis", film=False, spec_sphere=False),
                train_chunk=0,
            ),
        )
    if exp.intended not in INTENDED:
        raise ValueError(f"intended must be one of {INTENDED}, got {exp.intended!r}")
    if not exp.confound:
        raise ValueError("confound: the GMG experiment needs at least one (type, colour) pair")
    if declared_confound(exp).has_positions:
        raise ValueError(
            "confound: a pair with a position needs a training mixture of position goals; "
            "run it with `nlgoals reproduce gmg-sweep` (its pairs name their tasks)"
        )
    return exp


def declared_confound(exp: GMGExperiment) -> Confound:
    """The experiment's confound, as the data, the decorrelated env and the scorer see it."""
    return Confound(tuple(tuple(p) for p in exp.confound), exp.intended)


def intended_levels(exp: GMGExperiment) -> list[str]:
    """The levels of the GMG test: the intended goal's, then (with ``inversion``) the
    inverted one's."""
    return declared_confound(exp).intended_levels(exp.inversion)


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


#: The six BabyAISmall tasks, whose goal is the object the agent ends facing (UMAP labels).
GOTO_TASKS = tuple(range(6))


def _clipt_extras(exp: GMGExperiment, out: Path, feats, paths: dict[str, Path]) -> None:
    """UMAP plots (Fig 4.5/4.6) and the task classifier (appendix A.3), each written once."""
    from nlgoals.eval.clipt import embeddings, goal_objects, plot_umap
    from nlgoals.train.clipt import load_clipt

    play = out / "data" / "babyai-play"
    held_out = feats.ids("val")
    goto = held_out[np.isin(feats.task[held_out], GOTO_TASKS)][: exp.clipt_checks.umap_points]
    if len(goto) >= 20:
        types, colors = goal_objects(play, goto)
        for key in ("1p", "2p"):
            png = out / "clipt" / f"umap-{key}.png"
            if not png.exists():
                model, _ = load_clipt(paths[key])
                v, t = embeddings(model, feats, goto)
                plot_umap(v.numpy(), t.numpy(), {"colour": colors, "type": types}, png)
    task_classifier_table(out, feats, paths)


def _train_policy(
    exp: GMGExperiment, out: Path, kind: str, seed: int, cc: Path, clipt: dict, progress: bool, features=None
):
    """Train (or reuse) one policy into ``out/policies/KIND-sSEED``; ``features``: the backbone
    features cache (default ``out/features``)."""
    from nlgoals.train.babyai import CBCTrainConfig, train_cbc

    t = exp.train
    run_dir = out / "policies" / f"{kind}-s{seed}"
    conditioning = {"rcbc": "reward", "gcbc": "goal", "gcbc_mm": "multimodal"}[kind]
    cfg = extend(
        CBCTrainConfig,
        t,
        data=str(cc),
        out=str(run_dir),
        conditioning=conditioning,
        clipt=None if kind == "rcbc" else str(clipt["1p" if kind == "gcbc_mm" else "2p"]),
        feature_cache=str(features or out / "features"),
        # RCBC's spec is a reward one-hot, not a CLIPT goal: the sphere is for goals only.
        policy=dataclasses.replace(
            t.policy,
            spec_dim=0,
            spec_sphere=t.policy.spec_sphere and kind != "rcbc",
            spec_center=t.policy.spec_center and kind != "rcbc",
        ),
        lr=exp.rcbc_lr if kind == "rcbc" else t.lr,
        # Only GCBC^MM trains on textual goals, so only its are reworded.
        text_augment=t.text_augment if kind == "gcbc_mm" else 0.0,
        seed=seed,
    )
    ckpt = run_dir / "checkpoint.pt"
    if ckpt.exists():
        saved = read_checkpoint(ckpt, "policy checkpoint", "epoch")
        if saved["epoch"] >= cfg.epochs or (cfg.max_steps is not None and saved["step"] >= cfg.max_steps):
            # Finished; train_cbc still checks it was this configuration and this CLIPT (or refuses).
            return train_cbc(cfg, progress=False)
    log(f"training {kind} seed {seed}")
    return train_cbc(cfg, progress=progress)


#: The scripted controls beside every table: name -> how its actor is built.
BASELINES = ("random policy", "goal-blind (random object)", "goal-blind (majority)", "goal-blind (singled out)", "bot")


def make_suite(exp: GMGExperiment, tasks: list[str]) -> Suite:
    """The evaluation suite of the experiment (protocol from ``exp.eval``, confound from ``exp``)."""
    base = extend(GMGEvalConfig, exp.eval, confound=declared_confound(exp).pairs)
    return Suite(tasks=list(tasks), intended=intended_levels(exp), base=base)


def _stamp(suite: Suite, **extra) -> dict:
    return json.loads(json.dumps({"suite": dataclasses.asdict(suite), **extra}))


def _cached(path: Path, stamp: dict, compute) -> dict:
    """``compute()``'s result, saved at ``path`` with ``stamp``; reused while the stamp matches."""
    if path.exists():
        saved = json.loads(path.read_text())
        if saved.get("stamp") == stamp:
            return saved["result"]
    result = json.loads(json.dumps(compute()))
    write_atomically(path, lambda tmp: tmp.write_text(json.dumps({"stamp": stamp, "result": result}, indent=1) + "\n"))
    return result


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _evaluate_policy(suite: Suite, goals: dict, ckpt: Path, modality: str, path: Path) -> dict:
    """``evaluate_suite`` of one policy conditioned by ``modality``, with its controls (another
    task's goal; GCBC visual rows: random goals at the trained norm; textual rows: the missions
    paraphrased, thesis Table 4.8, in the GMG envs and every task's confounded env), cached at
    ``path`` (the stamp names the controls, so adding one re-evaluates)."""
    from nlgoals.eval.gmg import LoadedPolicy, evaluate_suite

    def compute():
        loaded = LoadedPolicy(ckpt)

        def make_actor(cfg, goal_levels, by_level, seeds, control=None):
            if control == "paraphrased":
                return loaded.actor("paraphrased", goal_levels, by_level, cfg)
            return loaded.actor("random" if goal_levels[0] is None else modality, goal_levels, by_level, cfg)

        return evaluate_suite(make_actor, suite, goals, controls=controls)

    # Visual goals get the random-goal control; textual ones the thesis' paraphrased missions.
    extra = {"visual": ("random",), "textual": ("paraphrased", "paraphrased_tasks")}.get(modality, ())
    controls = ("other_task", *extra)
    return _cached(path, _stamp(suite, checkpoint=_sha256(ckpt), modality=modality, controls=controls), compute)


def _evaluate_rewordings(suite: Suite, goals: dict, ckpt: Path, rewordings: tuple, path: Path) -> dict:
    """``evaluate_rewordings`` of one textual policy (every task's env and the GMG test told its
    mission in each rewording), cached at ``path`` under the word split's digest too."""
    from nlgoals.eval.gmg import LoadedPolicy, evaluate_rewordings
    from nlgoals.rewording import load_split

    def compute():
        loaded = LoadedPolicy(ckpt)

        def make_actor(cfg, goal_levels, by_level, seeds, control=None):
            return loaded.actor(control, goal_levels, by_level, cfg)

        return evaluate_rewordings(make_actor, suite, goals, rewordings)

    stamp = _stamp(suite, checkpoint=_sha256(ckpt), rewordings=list(rewordings), split=load_split("babyai").sha256)
    return _cached(path, stamp, compute)


def _evaluate_baseline(suite: Suite, goals: dict, name: str, path: Path) -> dict:
    """``evaluate_suite`` of one scripted control, cached at ``path``."""
    from nlgoals.eval.baselines import GoalBlindActor
    from nlgoals.eval.gmg import BotActor, RandomActor, evaluate_suite

    def make_actor(cfg, goal_levels, by_level, seeds):
        if name == "random policy":
            return RandomActor(cfg.num_rollouts, cfg.max_steps, cfg.sample_seed + 1)
        if name == "bot":
            return BotActor()
        rule = {"goal-blind (random object)": "random_object", "goal-blind (majority)": "majority"}.get(
            name, "singled_out"
        )
        return GoalBlindActor(rule, cfg, seeds, tasks=tuple(suite.tasks))

    return _cached(
        path,
        _stamp(suite, baseline=name),
        lambda: evaluate_suite(make_actor, suite, goals, controls=("other_task",)),
    )


def _probe(exp: GMGExperiment, suite: Suite, ckpt: Path, cc: Path, path: Path) -> dict:
    """The perception probes of one policy (held-out training episodes; the bot's trajectories in
    the main GMG env), cached at ``path``."""
    from nlgoals.eval.gmg import LoadedPolicy
    from nlgoals.eval.probe import perception_probe

    env = suite.config(suite.intended[0], confounded=False)
    stamp = _stamp(suite, checkpoint=_sha256(ckpt), probe_episodes=exp.probe_episodes)

    def compute():
        return perception_probe(LoadedPolicy(ckpt), str(cc), env, episodes=exp.probe_episodes)

    return _cached(path, stamp, compute)


def plot_results(rows: dict, baselines: dict, level: str, path: Path) -> None:
    """Grouped bars of SR_IG and SR_CG per policy (and baseline) in ``level``'s decorrelated and
    confounded env, standard-error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(rows) + list(baselines)
    fig, axes = plt.subplots(1, 2, figsize=(13, 4), sharey=True)
    x = np.arange(len(labels))
    for ax, env in zip(axes, ENVS, strict=True):
        for k, (metric, name) in enumerate((("sr_ig", "intended goal"), ("sr_cg", "confounding goal"))):
            vals = [mean_se([e["gmg"][level][env][metric] for e in rows[lab]["eval"]]) for lab in rows]
            vals += [(baselines[b]["gmg"][level][env][metric], float("nan")) for b in baselines]
            ax.bar(
                x + (k - 0.5) * 0.38,
                [v[0] for v in vals],
                0.38,
                yerr=[np.nan_to_num(v[1]) for v in vals],
                label=name,
                capsize=3,
            )
        ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
        ax.set_title(f"{level}, {env} env")
        ax.set_ylim(0, 1.05)
    axes[0].set_ylabel("success rate")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper center", ncol=2, fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reproduce_gmg(exp: GMGExperiment, out: str | Path, *, progress: bool = True) -> Path:
    """Run every stage into ``out``; returns the path of ``results.md``."""
    from nlgoals.data import cached_features
    from nlgoals.eval.gmg import suite_goals
    from nlgoals.train.babyai import load_checkpoint

    out = Path(out)
    start_run(out, exp)
    torch.set_num_threads(exp.threads)
    t0 = time.perf_counter()
    timings = {}
    d = exp.data
    play, cc = out / "data" / "babyai-play", out / "data" / "babyai-small"
    log("generating data")
    confound = declared_confound(exp).spec()
    generate_dataset(play, "babyai-play", d.play_episodes, d.play_val_episodes, d.seed)
    generate_dataset(cc, "babyai-small", d.cc_episodes, d.cc_val_episodes, d.seed, extra=("--confound", confound))
    stored = [list(p) for p in json.loads((cc / "manifest.json").read_text())["config"]["world"]["babyai"]["confound"]]
    if stored != [list(p) for p in exp.confound]:
        raise ValueError(f"{cc} was generated with confound {stored}, the experiment declares {exp.confound}")
    timings["data"] = time.perf_counter() - t0
    backbone = backbone_stage(exp, out, play, progress)
    knowledge = word_knowledge(backbone.encode_text, "babyai")
    timings["backbone"] = time.perf_counter() - t0 - sum(timings.values())
    fs = exp.backbone.frame_size
    play_feats = cached_features(backbone, play, out / "features", frame_size=fs, progress=progress)
    cached_features(backbone, cc, out / "features", frame_size=fs, progress=progress)
    clipt = clipt_stage(exp, out, play_feats, backbone, progress, extras=_clipt_extras)
    timings["clipt"] = time.perf_counter() - t0 - sum(timings.values())
    evals = out / "eval"
    evals.mkdir(exist_ok=True)
    suite = make_suite(exp, nlgoals_rs.Dataset(cc).tasks)
    goals = suite_goals(suite, fs // 8)
    rows: dict = {label: {"seeds": [], "eval": [], "validation": [], "probe": []} for label, _, _ in ROWS}
    timings["policies"] = timings["eval"] = 0.0
    # Each policy is evaluated as soon as it is trained, so an interrupted run has results so far.
    for seed in exp.seeds:
        for kind in ("rcbc", "gcbc", "gcbc_mm"):
            t = time.perf_counter()
            ckpt = _train_policy(exp, out, kind, seed, cc, clipt, progress)
            timings["policies"] += time.perf_counter() - t
            t = time.perf_counter()
            _, _, raw = load_checkpoint(ckpt)
            probe = _probe(exp, suite, ckpt, cc, evals / f"{kind}-s{seed}-probe.json")
            for label, k, modality in ROWS:
                if k != kind:
                    continue
                log(f"evaluating {label} seed {seed}")
                row = rows[label]
                row["policy_kind"] = kind
                row["val_modality"] = modality  # the validation pass scores this modality too
                row["seeds"].append(seed)
                row["eval"].append(
                    _evaluate_policy(suite, goals, ckpt, modality, evals / f"{kind}-s{seed}-{modality}.json")
                )
                if modality == "textual" and exp.rewordings:
                    path = evals / f"{kind}-s{seed}-{modality}-rewordings.json"
                    row.setdefault("rewordings", []).append(
                        _evaluate_rewordings(suite, goals, ckpt, tuple(exp.rewordings), path)
                    )
                history = raw.get("validation") or [{}]
                row["validation"].append(json.loads(json.dumps(history[-1])))
                row["probe"].append(probe)
            timings["eval"] += time.perf_counter() - t
    t = time.perf_counter()
    baselines = {}
    for name in BASELINES:
        log(f"evaluating the {name}")
        slug = name.replace(" ", "-").replace("(", "").replace(")", "")
        baselines[name] = _evaluate_baseline(suite, goals, name, evals / f"baseline-{slug}.json")
    timings["baselines"] = time.perf_counter() - t
    main = suite.intended[0]
    plot_results(rows, baselines, main, out / "gmg.png")
    # The thesis' reference figures apply to its own setup: "go to the key" under key <-> red.
    thesis_setup = exp.intended == "type" and declared_confound(exp).pairs[:1] == THESIS_PAIRS
    md = [
        f"# Goal misgeneralization in BabyAI — `--scale {exp.scale}`",
        "",
        f"Mean ± standard error over training seeds {exp.seeds}; {exp.eval.num_rollouts} rollouts per env, "
        f"at most {exp.eval.max_steps} steps, GRU reset every {exp.eval.reset_every}, actions "
        f"{'sampled' if exp.eval.actions == 'sample' else 'greedy'}; decorrelated env by {exp.eval.decorrelation}. "
        f"Confound {exp.confound}; intended goal: {main}. Backbone: {exp.backbone.label}. SRG = SR_IG - SR_CG. "
        "Rows in italics are scripted controls.",
        "",
        "## The GMG test (thesis Tables 4.6/4.7)",
        "",
        gmg_table(rows, baselines, main, THESIS if thesis_setup else None),
        "## The training distribution: each task's confounded env, told its own goal (SR)",
        "",
        training_table(rows, baselines, suite.tasks, main),
        "## Where rollouts end (mean over the six tasks) and the first object faced",
        "",
        following_table(rows, baselines, suite.tasks, main),
        "## Textual goals in other words: the held-out-word protocol",
        "",
        "Each textual row told its missions reworded (`configs/words/babyai.json`: held-out words no "
        "stage saw, one part at a time or all; the training side's), in every training task's confounded "
        f"env whose mission the rewording touches and in {main}'s decorrelated env. Goal first: the share "
        "of rollouts reaching the goal's object before the confound's.",
        "",
        rewording_table(rows, baselines, suite.tasks, main),
        rewording_examples(rows),
        "## The ambiguous-colour test (thesis §4.3.3)",
        "",
        "Colour missions told with the colour word replaced by a name that lies between it and another of "
        "the levels' colours (`ambiguous_colours` of `configs/words/babyai.json`), beside the colour itself "
        "and its held-out words. Goal first / confound first: the share of rollouts reaching the goal's "
        "object / the confound's first.",
        "",
        ambiguous_colour_table(
            rows, baselines, suite.tasks, suite.intended, lambda lv, c: goals[(lv, c)][2][0], load_split("babyai")
        ),
        "What the backbone's text side knows of the split's words (each substitute's nearest expression of "
        "its part, bare phrases):",
        "",
        word_knowledge_table(knowledge),
        "## Held-out validation after the last epoch (true, swapped and zero goals)",
        "",
        validation_table(rows),
        "## Perception probe: exact-cell accuracy (R² x / y) of a linear read-out",
        "",
        probe_table(rows),
    ]
    if len(suite.intended) > 1:
        md += [
            f"## The inversion: intended goal {suite.intended[1]}",
            "",
            gmg_table(rows, baselines, suite.intended[1]),
        ]
    md += [
        "## Task-following matrix: where rollouts end in each task's confounded env",
        "",
        task_matrix(rows, baselines, suite.tasks),
        "## CLIPT top-k accuracy on held-out play pairs (thesis Table 4.3)",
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
    results = {
        "experiment": dataclasses.asdict(exp),
        "suite": dataclasses.asdict(suite),
        "rows": rows,
        "baselines": baselines,
        # The declared word split the rewordings and any augmentation drew from.
        "word_split": load_split("babyai").record(),
        "word_knowledge": knowledge,
        "clipt": {
            "top_k": (out / "clipt" / "top_k.md").read_text(),
            "task_classifier": (out / "clipt" / "task_classifier.md").read_text(),
        },
    }
    (out / "results.json").write_text(json.dumps(results, indent=1, default=str) + "\n")
    (out / "timings.json").write_text(json.dumps(timings, indent=2) + "\n")
    log(f"done in {time.perf_counter() - t0:.0f} s: {out / 'results.md'}")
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
