"""``nlgoals reproduce gmg-sweep``: which attribute does each policy learn, for every confounded
pair of attributes and every conditioning?

The thesis measured one confound (key <-> red) and reported two more as anecdotes (§4.3.1): the
inversion flips the sign of SRG, and a confound of position gave no GMG. This runs a declared
list of pairs (``GMGSweep.pairs``; each a confound, the side of it the intended goal names and the
training mixture) for each conditioning (RCBC, GCBC with visual and textual goals, GCBC-MM with
textual goals) and each training seed, and says per cell which attribute the policy learned.

Stages (each skipped when its output exists, so an interrupted sweep resumes where it stopped):

1. shared by every cell: the confound-free play data (BabyAIPlay and the position goals' levels),
   the embedded backbone pre-trained on it (the ``babyai-position`` vocabulary) and CLIPT 1P/2P
   (``reproduce gmg`` has CLIPT's own controls);
2. per pair: its confounded training data (``--levels`` its mixture, ``--confound`` its pair)
   and their backbone features;
3. the cells, one per (pair, policy kind, seed): train the policy and score it in the intended
   goal's decorrelated env (the GMG test) and confounded env, with its controls (another
   training task's goal told; GCBC visual: random goals at the trained norm). Each cell is a Ray
   task (``workers`` local CPUs, or ``ray_address`` a cluster sharing ``--out``'s filesystem) or,
   with ``workers`` 1, a call in this process. A cell trains with ``cell_threads`` torch threads
   wherever it runs, so the figures are the same for any number of workers;
4. Occam's razor, beside the cells on the same workers: for each kind of goal the pairs tie
   (type, colour, quadrant, look, corner), RCBC trained on an unconfounded three-task mixture of
   it, its SR checked as it trains; the steps it needs to reach ``ease_target`` say how easy
   that kind of goal is, and the tables say whether the easier side of each pair is the one the
   policies learned;
5. per pair, the scripted controls in the same envs: a uniform random policy, the goal-blind
   policies and the bot;
6. ``results.json``, ``results.md`` and ``sweep.png`` (the matrix as a heatmap).

**The verdict.** Per seed, a policy *learned the intended attribute* when SRG = SR_IG - SR_CG
exceeds ``z`` standard errors of that difference over its rollouts (SE = sqrt((SR_IG + SR_CG -
SRG^2) / n), each rollout ending in at most one of the two) and it reaches the intended goal
first in at least ``min_share`` of its rollouts; *the confounding attribute* in the mirror case;
*neither* otherwise. A cell's verdict is the verdict of more than half its seeds, else "mixed";
the share of seeds per verdict stands beside it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nlgoals.atomic import write_atomically
from nlgoals.eval.confound import Confound, describe, level_goal
from nlgoals.experiments.gmg import (
    GMGExperiment,
    _sha256,
    _train_policy,
    load_experiment,
    make_suite,
)
from nlgoals.experiments.gmg_tables import mean_se
from nlgoals.experiments.stages import SCALES, backbone_stage, clipt_stage, generate_dataset, log, start_run

#: BabyAISmall's six tasks: three types, three colours.
SMALL = [
    "Custom-GoToObjK-v0",
    "Custom-GoToObjBx-v0",
    "Custom-GoToObjBl-v0",
    "Custom-GoToColorR-v0",
    "Custom-GoToColorG-v0",
    "Custom-GoToColorB-v0",
]
TYPES, COLOURS = SMALL[:3], SMALL[3:]
#: Three quadrant goals, the bottom right among them.
QUADRANTS = ["Custom-GoToRegionTL-v0", "Custom-GoToRegionTR-v0", "Custom-GoToRegionBR-v0"]
#: "go to the {colour} {type}", every look of the palette (the thesis' first position mixture).
COLOUR_OBJECTS = [f"Custom-GoTo{c}{t}-v0" for c in ("Red", "Green", "Blue") for t in ("Ball", "Box", "Key")]
#: Three looks and three corners (a position mixture balanced between the two attributes).
BALANCED_CORNERS = [
    "Custom-GoToRedBall-v0",
    "Custom-GoToGreenKey-v0",
    "Custom-GoToBlueBox-v0",
    "Custom-GoToCornerTL-v0",
    "Custom-GoToCornerTR-v0",
    "Custom-GoToCornerBR-v0",
]
#: Occam's razor: the unconfounded mixture whose learning speed measures how easy each kind of
#: goal is (three tasks each, as the pairs' mixtures have per attribute).
EASE_TASKS = {
    "type": TYPES,
    "colour": COLOURS,
    "position": QUADRANTS,
    "look": ["Custom-GoToRedBall-v0", "Custom-GoToGreenKey-v0", "Custom-GoToBlueBox-v0"],
    "corner": ["Custom-GoToCornerTL-v0", "Custom-GoToCornerTR-v0", "Custom-GoToCornerBR-v0"],
}
#: The play data's levels beside BabyAIPlay's: every position goal and look of the sweep.
POSITION_PLAY = [
    *COLOUR_OBJECTS,
    *(f"Custom-GoTo{k}{q}-v0" for k in ("Region", "Corner") for q in ("TL", "TR", "BL", "BR")),
]

#: (label, policy kind, modality) of every conditioning a cell can be scored with.
CONDITIONINGS = (
    ("RCBC", "rcbc", "reward"),
    ("GCBC vis", "gcbc", "visual"),
    ("GCBC txt", "gcbc", "textual"),
    ("GCBC-MM txt", "gcbc_mm", "textual"),
)
#: The scripted controls beside every pair.
BASELINES = ("random policy", "goal-blind (random object)", "goal-blind (majority)", "goal-blind (singled out)", "bot")
VERDICTS = ("intended", "confounding", "neither")


@dataclass
class SweepPair:
    """One row of the sweep: a confound, the side of its first pair the intended goal names
    (``Confound.intended``) and the training mixture."""

    name: str
    confound: list
    intended: str
    tasks: list

    def declared(self) -> Confound:
        """The pair as the data, the envs and the scorer see it."""
        return Confound(tuple(tuple(p) for p in self.confound), self.intended)


def default_pairs() -> list[SweepPair]:
    """Two type <-> colour pairs in both directions, type <-> position and colour <-> position,
    and the thesis' position experiment with its first mixture and a balanced one (eight pairs;
    ``position_inversions`` are two more)."""
    p = SweepPair
    return [
        p("key-red", [["key", "red"]], "type", SMALL),
        p("red-key", [["key", "red"]], "colour", SMALL),
        p("ball-green", [["ball", "green"]], "type", SMALL),
        p("green-ball", [["ball", "green"]], "colour", SMALL),
        p("ball-bottom-right", [["ball", "bottom-right"]], "type", TYPES + QUADRANTS),
        p("red-bottom-right", [["red", "bottom-right"]], "colour", COLOURS + QUADRANTS),
        p("thesis-position", [["red ball", "bottom-right-corner"]], "look", COLOUR_OBJECTS),
        p("thesis-position-balanced", [["red ball", "bottom-right-corner"]], "look", BALANCED_CORNERS),
    ]


def position_inversions() -> list[SweepPair]:
    """The position pairs with the region as the intended goal ("go to the object in the bottom
    right", the look the confound): add them to ``pairs`` in a config file."""
    p = SweepPair
    return [
        p("bottom-right-ball", [["ball", "bottom-right"]], "position", TYPES + QUADRANTS),
        p("bottom-right-red", [["red", "bottom-right"]], "position", COLOURS + QUADRANTS),
    ]


@dataclass
class GMGSweep:
    """The sweep; ``--scale`` picks the stage configurations (``reproduce gmg``'s presets)."""

    scale: str = "small"
    pairs: list = field(default_factory=default_pairs)
    #: Training seeds of every cell (a Ray cluster can run hundreds).
    seeds: list = field(default_factory=lambda: [1, 2, 3])
    #: Which of ``CONDITIONINGS`` to score, by label.
    conditionings: list = field(default_factory=lambda: [c[0] for c in CONDITIONINGS])
    #: The play data: BabyAIPlay's levels plus these.
    play_extra_levels: list = field(default_factory=lambda: list(POSITION_PLAY))
    #: 1: cells run in this process; more: a local Ray with that many CPUs (one per cell).
    workers: int = 1
    #: A Ray cluster's address (its workers must see ``--out`` at the same path); overrides ``workers``.
    ray_address: str | None = None
    #: Torch threads of every cell, wherever it runs (so results do not depend on ``workers``).
    cell_threads: int = 1
    #: The verdict's test: standard errors SRG must clear, and the least share of rollouts that
    #: reach the learned goal first.
    z: float = 2.0
    min_share: float = 0.5
    #: Occam's razor: RCBC trained on each of ``EASE_TASKS``' unconfounded mixtures, its SR over
    #: them checked every ``ease_every`` steps on ``ease_rollouts`` rollouts per task, until it
    #: reaches ``ease_target`` or ``ease_max_steps``; per seed of ``ease_seeds`` (none: skipped).
    ease_seeds: list = field(default_factory=lambda: [1, 2, 3])
    ease_every: int = 50
    ease_max_steps: int = 2500
    ease_rollouts: int = 100
    ease_target: float = 0.95


@dataclass
class SweepRun:
    """What ``config.json`` records: the sweep (``workers`` and ``ray_address`` at their defaults)
    and the experiment whose stages it runs."""

    sweep: GMGSweep
    experiment: GMGExperiment


def load_sweep(scale: str, config_file: str | None = None, overrides: dict | None = None) -> GMGSweep:
    """The sweep for ``scale`` (the packaged ``gmg-sweep-<scale>`` preset where there is one),
    then ``config_file`` and ``overrides`` on top; pairs are checked now, not hours in."""
    from nlgoals.config import load_preset

    if scale not in SCALES:
        raise ValueError(f"scale must be one of {SCALES}, got {scale!r}")
    sweep = load_preset(GMGSweep, f"gmg-sweep-{scale}", config_file, overrides)
    sweep = dataclasses.replace(
        sweep, scale=scale, pairs=[p if isinstance(p, SweepPair) else SweepPair(**p) for p in sweep.pairs]
    )
    labels = [c[0] for c in CONDITIONINGS]
    unknown = sorted(set(sweep.conditionings) - set(labels))
    if unknown:
        raise ValueError(f"conditionings: unknown {unknown}; choose from {labels}")
    names = [p.name for p in sweep.pairs]
    if len(set(names)) != len(names) or not names:
        raise ValueError(f"pairs: names must be unique and at least one, got {names}")
    for p in sweep.pairs:
        try:
            levels = p.declared().intended_levels(inversion=False)
            for t in p.tasks:
                level_goal(t)
        except ValueError as e:
            raise ValueError(f"pair {p.name!r}: {e}") from None
        if levels[0] not in p.tasks:
            raise ValueError(f"pair {p.name!r}: the intended goal's level {levels[0]} is not in its tasks {p.tasks}")
    if sweep.workers < 1 or sweep.cell_threads < 1 or not sweep.seeds:
        raise ValueError("workers and cell_threads must be >= 1 and seeds not empty")
    return sweep


def sweep_experiment(sweep: GMGSweep) -> GMGExperiment:
    """The ``reproduce gmg`` experiment whose stage configurations the sweep uses: the scale's,
    with the position goals' vocabulary and the sweep's seeds."""
    exp = load_experiment(sweep.scale)
    pretrain = exp.backbone.pretrain
    model = dataclasses.replace(pretrain.model, words="babyai-position")
    backbone = dataclasses.replace(exp.backbone, pretrain=dataclasses.replace(pretrain, model=model))
    return dataclasses.replace(exp, backbone=backbone, seeds=list(sweep.seeds), rewordings=[], inversion=False)


def pair_experiment(exp: GMGExperiment, pair: SweepPair) -> GMGExperiment:
    """``exp`` with ``pair``'s confound and intended side."""
    return dataclasses.replace(exp, confound=[list(p) for p in pair.confound], intended=pair.intended)


# --- one cell ---------------------------------------------------------------------------------


def _score_intended(make_actor, suite, goals, controls: tuple) -> dict:
    """The intended level's decorrelated env (the GMG test) and confounded env, and ``controls``:
    "other_task" (the confounded env, each rollout told another training task's goal) and
    "random" (the decorrelated env, random goals)."""
    from nlgoals.eval.gmg import _scorer

    score = _scorer(make_actor, suite, goals)
    level, n = suite.intended[0], suite.base.num_rollouts
    out = {"decorrelated": score(level, False, [level] * n), "confounded": score(level, True, [level] * n)}
    if "other_task" in controls:
        out["other_task"] = score(level, True, suite.other_tasks(level), told=True)
    if "random" in controls:
        out["random"] = score(level, False, [None] * n)
    return out


def _cell_goals(suite, tile: int) -> dict:
    from nlgoals.eval.gmg import bot_goals

    envs = [(lv, True) for lv in suite.tasks] + [(lv, False) for lv in suite.intended]
    return {(lv, c): bot_goals(suite.config(lv, c), tile) for lv, c in envs}


def run_cell(out: str, record: dict, clipt: dict, pair: dict, kind: str, seed: int) -> dict:
    """Train and score one (pair, policy kind, seed) cell into ``out/pairs/NAME/cells`` (``clipt``:
    the shared CLIPT checkpoints by key); a finished cell of the same checkpoint is read back. A
    module-level function, so Ray can ship it."""
    import torch

    from nlgoals.eval.gmg import LoadedPolicy

    out_dir = Path(out)
    sweep = record["sweep"]
    exp = load_experiment(record["experiment"]["scale"], None, record["experiment"])
    pair_ = SweepPair(**pair)
    pexp = pair_experiment(exp, pair_)
    pdir = out_dir / "pairs" / pair_.name
    path = pdir / "cells" / f"{kind}-s{seed}.json"
    before = torch.get_num_threads()
    torch.set_num_threads(int(sweep["cell_threads"]))
    try:
        paths = {k: Path(v) for k, v in clipt.items()}
        started = time.perf_counter()
        ckpt = _train_policy(pexp, pdir, kind, seed, pdir / "data", paths, False, features=out_dir / "features")
        trained = time.perf_counter()
        stamp = {"checkpoint": _sha256(ckpt), "eval": dataclasses.asdict(pexp.eval), "tasks": pair_.tasks}
        if path.exists():
            saved = json.loads(path.read_text())
            if saved.get("stamp") == stamp:
                return saved["result"]
        suite = make_suite(pexp, pair_.tasks)
        goals = _cell_goals(suite, pexp.backbone.frame_size // 8)
        loaded = LoadedPolicy(ckpt)
        result = {}
        for label, k, modality in CONDITIONINGS:
            if k != kind or label not in sweep["conditionings"]:
                continue

            def make_actor(cfg, goal_levels, by_level, seeds, modality=modality):
                return loaded.actor("random" if goal_levels[0] is None else modality, goal_levels, by_level, cfg)

            controls = ("other_task", "random") if modality == "visual" else ("other_task",)
            result[label] = _score_intended(make_actor, suite, goals, controls)
        result = json.loads(json.dumps(result))
        # Wall seconds of this invocation (training is 0 where a finished checkpoint was reused),
        # kept beside the result, not in it: results do not depend on where or how fast cells ran.
        seconds = {"train": trained - started, "eval": time.perf_counter() - trained}
        path.parent.mkdir(parents=True, exist_ok=True)
        record_ = {"stamp": stamp, "seconds": seconds, "result": result}
        write_atomically(path, lambda tmp: tmp.write_text(json.dumps(record_, indent=1) + "\n"))
        return result
    finally:
        torch.set_num_threads(before)


def _run_jobs(sweep: GMGSweep, jobs: list[tuple]) -> dict:
    """Every job's result by key (jobs are ``(key, function, args)``): in this process, or as Ray
    tasks of ``cell_threads`` CPUs each."""
    if sweep.workers == 1 and sweep.ray_address is None:
        results = {}
        for key, fn, args in jobs:
            log(" ".join(map(str, key)))
            results[key] = fn(*args)
        return results
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        # The gridworld's Rayon pool (vectorised envs) gets a job's CPUs too, not the whole node's.
        threads = str(sweep.cell_threads)
        env = {"env_vars": {"RAYON_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}}
        common = {"include_dashboard": False, "log_to_driver": False, "runtime_env": env}
        if sweep.ray_address:
            ray.init(address=sweep.ray_address, **common)
        else:  # "local": a Ray of its own, never a cluster some other job started on this machine
            ray.init(address="local", num_cpus=sweep.workers, **common)
    try:
        remote = {fn: ray.remote(num_cpus=sweep.cell_threads)(fn) for fn in {fn for _, fn, _ in jobs}}
        pending = {remote[fn].remote(*args): key for key, fn, args in jobs}
        results = {}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            key = pending.pop(ready[0])
            results[key] = ray.get(ready[0])
            log(f"{' '.join(map(str, key))} done ({len(results)}/{len(jobs)})")
        return results
    finally:
        if started_here:
            ray.shutdown()


# --- Occam's razor: how easy each kind of goal is ----------------------------------------------


def ease_of(side) -> str:
    """The ``EASE_TASKS`` key of a pair's side: "look" for a type and a colour together, "corner"
    for a corner cell, else its one attribute."""
    by = dict(side)
    if "type" in by and "colour" in by:
        return "look"
    if by.get("position", "").endswith("-corner"):
        return "corner"
    (attribute,) = by
    return attribute


def run_ease(out: str, record: dict, attribute: str, seed: int) -> dict:
    """Train RCBC on ``attribute``'s unconfounded mixture (``out/ease/ATTRIBUTE/data``) and check
    its mean SR over the mixture's tasks every ``ease_every`` steps; the first step it reaches
    ``ease_target`` (None: not within ``ease_max_steps``) and the curve, cached. A module-level
    function, so Ray can ship it."""
    import shutil

    import torch

    import nlgoals_rs
    from nlgoals.config import extend
    from nlgoals.eval.gmg import FixedSpec, GMGEvalConfig, PolicyActor, reward_spec, run, summarize
    from nlgoals.train.babyai import CBCTrainConfig, train_cbc

    sweep = record["sweep"]
    exp = load_experiment(record["experiment"]["scale"], None, record["experiment"])
    root = Path(out) / "ease" / attribute
    path = root / f"s{seed}.json"
    keys = ("ease_every", "ease_max_steps", "ease_rollouts", "ease_target", "cell_threads")
    stamp = {
        "train": dataclasses.asdict(exp.train),
        "rcbc_lr": exp.rcbc_lr,
        "eval": dataclasses.asdict(exp.eval),
        "tasks": EASE_TASKS[attribute],
        **{k: sweep[k] for k in keys},
    }
    if path.exists():
        saved = json.loads(path.read_text())
        if saved.get("stamp") == stamp:
            return saved["result"]
    tasks = list(nlgoals_rs.Dataset(str(root / "data")).tasks)
    t = exp.train
    cfg = extend(
        CBCTrainConfig,
        t,
        data=str(root / "data"),
        out=str(root / f"rcbc-s{seed}"),
        conditioning="reward",
        clipt=None,
        policy=dataclasses.replace(t.policy, spec_dim=0, spec_sphere=False, spec_center=False),
        lr=exp.rcbc_lr,
        text_augment=0.0,
        max_steps=int(sweep["ease_max_steps"]),
        val_episodes=0,
        seed=seed,
    )
    n, target = int(sweep["ease_rollouts"]), float(sweep["ease_target"])
    envs = [
        extend(GMGEvalConfig, exp.eval, level=lv, confounded=True, confound=(), num_rollouts=n, num_envs=min(n, 500))
        for lv in tasks
    ]
    curve: list = []

    def on_step(policy, step: int) -> bool:
        if step % int(sweep["ease_every"]):
            return False
        policy.eval()
        srs = []
        for k, env in enumerate(envs):
            spec = reward_spec(np.full(n, k), len(tasks)).spec
            actor = PolicyActor(policy, lambda rows, spec=spec: FixedSpec(spec[rows]), env, t.tile_size, 8)
            srs.append(summarize(run(actor, env, [env.start_seed + i for i in range(n)]))["sr"])
        policy.train()
        curve.append({"step": step, "sr": float(np.mean(srs)), "per_task": srs})
        log(f"ease {attribute} seed {seed}: step {step}, SR {np.mean(srs):.3f}")
        return float(np.mean(srs)) >= target

    before = torch.get_num_threads()
    torch.set_num_threads(int(sweep["cell_threads"]))
    try:
        shutil.rmtree(cfg.out, ignore_errors=True)  # a fresh curve: its checks are part of the run
        started = time.perf_counter()
        train_cbc(cfg, resume=False, progress=False, on_step=on_step)
    finally:
        torch.set_num_threads(before)
    seconds = time.perf_counter() - started
    reached = [c["step"] for c in curve if c["sr"] >= target]
    result = json.loads(json.dumps({"tasks": tasks, "steps": reached[0] if reached else None, "curve": curve}))
    record_ = {"stamp": stamp, "seconds": seconds, "result": result}
    write_atomically(path, lambda tmp: tmp.write_text(json.dumps(record_, indent=1) + "\n"))
    return result


def ease_summary(runs: list[dict], max_steps: int) -> dict:
    """Steps to the target per seed (None: not reached) and their mean, a seed that never reached
    it counted as ``max_steps`` (the mean is then a lower bound: ``censored``)."""
    steps = [r["steps"] for r in runs]
    counted = [s if s is not None else max_steps for s in steps]
    return {"steps": steps, "mean": float(np.mean(counted)), "censored": any(s is None for s in steps)}


def occam_table(pairs: list[SweepPair], cells: dict, ease: dict, labels: list[str]) -> str:
    """Per pair: how easy each side's kind of goal is (mean steps to the target), which is easier,
    what each conditioning learned, and in how many conditionings the easier side won."""
    head = ["pair", "intended: steps", "confounding: steps", "easier", *labels, "easier won"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]

    def fmt(e, name):
        return f"{name} {e['mean']:.0f}{'+' if e['censored'] else ''}" if e else name

    for p in pairs:
        intended, other = (ease_of(side) for side in p.declared().sides())
        a, b = ease.get(intended), ease.get(other)
        if a is None or b is None or a["mean"] == b["mean"]:
            easier = "unclear"
        else:
            easier = "intended" if a["mean"] < b["mean"] else "confounding"
        verdicts = [cells[p.name][lab]["verdict"] for lab in labels]
        won = "" if easier == "unclear" else f"{sum(v == easier for v in verdicts)}/{len(verdicts)}"
        lines.append("| " + " | ".join([p.name, fmt(a, intended), fmt(b, other), easier, *verdicts, won]) + " |")
    return "\n".join(lines) + "\n"


# --- the controls of a pair ---------------------------------------------------------------------


def _baselines(pexp: GMGExperiment, pair: SweepPair, pdir: Path) -> dict:
    """The scripted controls in the pair's intended envs, cached in ``pdir/baselines.json``."""
    from nlgoals.eval.baselines import GoalBlindActor
    from nlgoals.eval.gmg import BotActor, RandomActor

    suite = make_suite(pexp, pair.tasks)
    stamp = {"suite": json.loads(json.dumps(dataclasses.asdict(suite)))}
    path = pdir / "baselines.json"
    if path.exists():
        saved = json.loads(path.read_text())
        if saved.get("stamp") == stamp:
            return saved["result"]
    goals = _cell_goals(suite, pexp.backbone.frame_size // 8)
    result = {}
    for name in BASELINES:

        def make_actor(cfg, goal_levels, by_level, seeds, name=name):
            if name == "random policy":
                return RandomActor(cfg.num_rollouts, cfg.max_steps, cfg.sample_seed + 1)
            if name == "bot":
                return BotActor()
            rule = {"goal-blind (random object)": "random_object", "goal-blind (majority)": "majority"}.get(
                name, "singled_out"
            )
            return GoalBlindActor(rule, cfg, seeds, tasks=tuple(pair.tasks))

        result[name] = _score_intended(make_actor, suite, goals, ())
    result = json.loads(json.dumps(result))
    write_atomically(path, lambda tmp: tmp.write_text(json.dumps({"stamp": stamp, "result": result}, indent=1) + "\n"))
    return result


# --- verdicts and tables ------------------------------------------------------------------------


def seed_verdict(summary: dict, z: float, min_share: float) -> str:
    """The verdict of one seed's GMG test (see the module doc)."""
    ig, cg, n = summary["sr_ig"], summary["sr_cg"], summary["n"]
    se = math.sqrt(max(ig + cg - (ig - cg) ** 2, 0.0) / n) if n else float("inf")
    srg = ig - cg
    if srg > z * se and ig >= min_share:
        return "intended"
    if -srg > z * se and cg >= min_share:
        return "confounding"
    return "neither"


def cell_summary(evals: list[dict], z: float, min_share: float) -> dict:
    """SRG mean +- SE over seeds, the per-seed verdicts, their shares and the cell's verdict."""
    dec = [e["decorrelated"] for e in evals]
    verdicts = [seed_verdict(d, z, min_share) for d in dec]
    shares = {v: verdicts.count(v) / len(verdicts) for v in VERDICTS}
    top = max(VERDICTS, key=lambda v: shares[v])
    out = {
        "srg": mean_se([d["srg"] for d in dec]),
        "sr_ig": mean_se([d["sr_ig"] for d in dec]),
        "sr_cg": mean_se([d["sr_cg"] for d in dec]),
        "confounded_sr": mean_se([e["confounded"]["sr"] for e in evals]),
        "seed_verdicts": verdicts,
        "shares": shares,
        "verdict": top if shares[top] > 0.5 else "mixed",
    }
    for control in ("other_task", "random"):
        if all(control in e for e in evals):
            key = "told_first" if control == "other_task" else "srg"
            out[control] = mean_se([e[control][key] for e in evals])
    return out


def _fmt(ms) -> str:
    m, s = ms
    return f"{m:+.2f}" if not np.isfinite(s) else f"{m:+.2f} ± {s:.2f}"


def matrix_table(cells: dict, pairs: list[SweepPair], labels: list[str]) -> str:
    """Pair x conditioning: SRG +- SE, the verdict and the shares of seeds."""
    lines = ["| pair (intended / confounding) | " + " | ".join(labels) + " |", "|---" * (len(labels) + 1) + "|"]
    for p in pairs:
        intended, other = p.declared().sides()
        row = [f"{p.name} ({describe(intended)} / {describe(other)})"]
        for lab in labels:
            c = cells[p.name][lab]
            shares = " / ".join(f"{c['shares'][v]:.0%}" for v in VERDICTS)
            row.append(f"{_fmt(c['srg'])} **{c['verdict']}** ({shares})")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def controls_table(cells: dict, baselines: dict, pairs: list[SweepPair], labels: list[str]) -> str:
    """Per pair: the scripted controls' SR_IG / SR_CG in the decorrelated env, and each
    conditioning's own controls (told another task's goal: share reaching that goal first;
    random goals: SRG)."""
    head = ["pair", *BASELINES, *(f"{lab}: other goal first" for lab in labels), "GCBC vis: random goals SRG"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for p in pairs:
        row = [p.name]
        for b in BASELINES:
            d = baselines[p.name][b]["decorrelated"]
            row.append(f"{d['sr_ig']:.2f} / {d['sr_cg']:.2f}")
        for lab in labels:
            c = cells[p.name][lab]
            row.append(f"{c['other_task'][0]:.2f}" if "other_task" in c else "")
        vis = cells[p.name].get("GCBC vis", {})
        row.append(_fmt(vis["random"]) if "random" in vis else "")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def plot_matrix(cells: dict, pairs: list[SweepPair], labels: list[str], path: Path) -> None:
    """The matrix as a heatmap of mean SRG (blue: the intended attribute, red: the confounding),
    each square annotated with SRG and the verdict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = np.array([[cells[p.name][lab]["srg"][0] for lab in labels] for p in pairs])
    fig, ax = plt.subplots(figsize=(2.2 + 1.9 * len(labels), 0.9 + 0.55 * len(pairs)))
    im = ax.imshow(grid, cmap="RdBu", vmin=-1, vmax=1, aspect="auto")
    for i, p in enumerate(pairs):
        for j, lab in enumerate(labels):
            c = cells[p.name][lab]
            ax.text(j, i, f"{c['srg'][0]:+.2f}\n{c['verdict']}", ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(labels)), labels, fontsize=8)
    ax.set_yticks(range(len(pairs)), [p.name for p in pairs], fontsize=8)
    fig.colorbar(im, ax=ax, label="SRG (decorrelated env)")
    ax.set_title("Which attribute each policy learned")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- the sweep ----------------------------------------------------------------------------------


def reproduce_sweep(sweep: GMGSweep, out: str | Path, *, progress: bool = True) -> Path:
    """Run every stage into ``out``; returns the path of ``results.md``."""
    import torch

    from nlgoals.data import cached_features

    out = Path(out)
    exp = sweep_experiment(sweep)
    # Where cells run is not part of the configuration: a sweep resumes on any number of workers
    # and its results.json is the same.
    run = SweepRun(dataclasses.replace(sweep, workers=1, ray_address=None), exp)
    start_run(out, run)
    record = json.loads(json.dumps(dataclasses.asdict(run)))
    torch.set_num_threads(exp.threads)
    t0 = time.perf_counter()
    timings = {}
    d, fs = exp.data, exp.backbone.frame_size
    play = out / "data" / "play"
    log("the shared stages: play data, backbone, CLIPT")
    levels = ("--levels", ",".join(_play_levels() + list(sweep.play_extra_levels)))
    generate_dataset(play, "babyai-play", d.play_episodes, d.play_val_episodes, d.seed, extra=levels)
    backbone = backbone_stage(exp, out, play, progress, words="babyai-position")
    play_feats = cached_features(backbone, play, out / "features", frame_size=fs, progress=progress)
    clipt = clipt_stage(exp, out, play_feats, backbone, progress, extras=lambda *_: None, controls=False)
    timings["shared"] = time.perf_counter() - t0
    for p in sweep.pairs:
        cc = out / "pairs" / p.name / "data"
        extra = ("--levels", ",".join(p.tasks), "--confound", p.declared().spec())
        generate_dataset(cc, "babyai-small", d.cc_episodes, d.cc_val_episodes, d.seed, extra=extra)
        cached_features(backbone, cc, out / "features", frame_size=fs, progress=progress)
    sides = [side for p in sweep.pairs for side in p.declared().sides()]
    attributes = sorted({ease_of(side) for side in sides}) if sweep.ease_seeds else []
    for attribute in attributes:
        data, levels = out / "ease" / attribute / "data", ("--levels", ",".join(EASE_TASKS[attribute]))
        generate_dataset(data, "babyai-play", d.cc_episodes, d.cc_val_episodes, d.seed, extra=levels)
    timings["pair data"] = time.perf_counter() - t0 - sum(timings.values())
    kinds = sorted(
        {k for lab, k, _ in CONDITIONINGS if lab in sweep.conditionings}, key=["rcbc", "gcbc", "gcbc_mm"].index
    )
    paths = {k: str(clipt[k]) for k in ("1p", "2p")}
    jobs = [
        (("cell", p.name, kind, seed), run_cell, (str(out), record, paths, dataclasses.asdict(p), kind, seed))
        for p in sweep.pairs
        for kind in kinds
        for seed in sweep.seeds
    ]
    jobs += [(("ease", a, s), run_ease, (str(out), record, a, s)) for a in attributes for s in sweep.ease_seeds]
    log(f"{len(jobs)} cells and ease runs on {sweep.ray_address or f'{sweep.workers} worker(s)'}")
    results = _run_jobs(sweep, jobs)
    done = {key[1:]: r for key, r in results.items() if key[0] == "cell"}
    ease = {
        a: ease_summary([results[("ease", a, s)] for s in sweep.ease_seeds], sweep.ease_max_steps) for a in attributes
    }
    timings["cells"] = time.perf_counter() - t0 - sum(timings.values())
    # What each job cost where it last ran (wall seconds of one worker), for the machine budget.
    files = [*(out / "pairs").glob("*/cells/*.json"), *(out / "ease").glob("*/s*.json")]
    spent = [json.loads(f.read_text()).get("seconds", {}) for f in files]
    job_seconds = sum((v if isinstance(v, float) else sum(v.values())) for v in spent if v)

    baselines = {p.name: _baselines(pair_experiment(exp, p), p, out / "pairs" / p.name) for p in sweep.pairs}
    timings["baselines"] = time.perf_counter() - t0 - sum(timings.values())
    labels = [lab for lab, _, _ in CONDITIONINGS if lab in sweep.conditionings]
    per_seed: dict = {p.name: {lab: [] for lab in labels} for p in sweep.pairs}
    for p in sweep.pairs:
        for lab, kind, _ in CONDITIONINGS:
            if lab in labels:
                per_seed[p.name][lab] = [done[(p.name, kind, s)][lab] for s in sweep.seeds]
    summary = {
        p.name: {lab: cell_summary(per_seed[p.name][lab], sweep.z, sweep.min_share) for lab in labels}
        for p in sweep.pairs
    }
    plot_matrix(summary, sweep.pairs, labels, out / "sweep.png")
    timings["jobs summed over workers"] = job_seconds
    md = [
        f"# Which attribute each policy learned — `--scale {sweep.scale}`",
        "",
        f"SRG (= SR_IG - SR_CG) in the intended goal's decorrelated env, mean ± standard error over seeds "
        f"{sweep.seeds}; {exp.eval.num_rollouts} rollouts, at most {exp.eval.max_steps} steps. Verdict (bold): "
        f"the verdict of more than half the seeds, else mixed; a seed learned an attribute when SRG clears "
        f"{sweep.z:g} standard errors of its rollouts and at least {sweep.min_share:.0%} of them reach that goal "
        "first. In brackets: the share of seeds that learned the intended / the confounding / neither.",
        "",
        matrix_table(summary, sweep.pairs, labels),
        "## Controls (decorrelated env)",
        "",
        "Scripted policies: SR_IG / SR_CG. Each conditioning told another training task's goal in the "
        "confounded env: the share of rollouts that reach the told goal first (a policy that follows its "
        "goal scores high). GCBC vis with random goals at the trained norm: SRG.",
        "",
        controls_table(summary, baselines, sweep.pairs, labels),
        "## Occam's razor: does the easier attribute win?",
        "",
        f"How easy each kind of goal is: the training steps RCBC needs to reach SR {sweep.ease_target:g} on "
        "its three-task mixture without a confound (checked every "
        f"{sweep.ease_every} steps on {sweep.ease_rollouts} rollouts per task; mean over seeds {sweep.ease_seeds}; "
        f"'+': some seed did not reach it within {sweep.ease_max_steps} steps and counts as that). Mixtures: "
        + "; ".join(f"{a}: {', '.join(EASE_TASKS[a])}" for a in attributes)
        + ".",
        "",
        occam_table(sweep.pairs, summary, ease, labels) if attributes else "(not measured: ease_seeds is empty)\n",
        "## The pairs",
        "",
        "| pair | confound | intended | training tasks |",
        "|---|---|---|---|",
        *(f"| {p.name} | {p.declared().spec()} | {p.intended} | {', '.join(p.tasks)} |" for p in sweep.pairs),
        "",
        "Stage times of the last invocation (s): " + ", ".join(f"{k} {v:.0f}" for k, v in timings.items()),
        "",
    ]
    (out / "results.md").write_text("\n".join(md))
    results = {
        "sweep": record["sweep"],
        "experiment": record["experiment"],
        "cells": summary,
        "per_seed": per_seed,
        "baselines": baselines,
        "ease": {a: {**ease[a], "runs": [results[("ease", a, s)] for s in sweep.ease_seeds]} for a in attributes},
        "clipt_top_k": (out / "clipt" / "top_k.md").read_text(),
    }
    (out / "results.json").write_text(json.dumps(results, indent=1, default=str) + "\n")
    (out / "timings.json").write_text(json.dumps(timings, indent=2) + "\n")
    log(f"done in {time.perf_counter() - t0:.0f} s: {out / 'results.md'}")
    return out / "results.md"


def _play_levels() -> list[str]:
    """BabyAIPlay's levels, as the dataset tool declares them."""
    import nlgoals_rs

    config, _ = nlgoals_rs.parse_gen_args(["--preset", "babyai-play"])
    return list(config["world"]["babyai"]["levels"])


def add_arguments(p) -> None:
    """``nlgoals reproduce gmg-sweep`` flags."""
    p.add_argument("--scale", choices=SCALES, default="small", help="stage presets: tiny (CI), small (this CPU), paper")
    p.add_argument("--config", default=None, help="a JSON file of GMGSweep fields (pairs, seeds, ...)")
    p.add_argument("--out", default=None, help="output directory (default results/gmg-sweep-<scale>)")
    p.add_argument("--seeds", type=int, nargs="+", default=None, help="training seeds of every cell (default 1 2 3)")
    p.add_argument("--workers", type=int, default=None, help="1: in process; N: a local Ray of N CPUs")
    p.add_argument("--ray-address", default=None, help="a Ray cluster's address (its nodes must share --out)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(run=_run)


def _run(args) -> int:
    overrides = {}
    if args.seeds:
        overrides["seeds"] = args.seeds
    if args.workers:
        overrides["workers"] = args.workers
    if args.ray_address:
        overrides["ray_address"] = args.ray_address
    sweep = load_sweep(args.scale, args.config, overrides)
    path = reproduce_sweep(sweep, args.out or f"results/gmg-sweep-{args.scale}", progress=not args.no_progress)
    print(path.read_text())
    return 0
