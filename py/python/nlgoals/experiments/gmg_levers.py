"""``nlgoals reproduce gmg-lever``: one policy lever measured on a finished GMG run's stages.

A lever (a JSON file of ``GMGExperiment`` fields, as ``reproduce gmg --config`` takes) that changes
only how policies are trained or evaluated need not redo the data, the backbone or CLIPT. This
reuses them from ``--base`` (a ``reproduce gmg`` output directory), trains the chosen policy kinds
for each seed under the lever into ``--out``, and scores each on what says whether it uses its goal
and follows held-out words:

- ``goal_gain`` of the last validation pass (nats per step; 0: the goal is ignored) and its
  training loss;
- mean SR and goal object first over the training tasks' confounded envs, told visual goals and
  textual ones, and told every part in the split's held-out words (``held_out:all``); the textual
  goals are also told the experiment's other rewordings (``rewordings``: each part alone, the
  training side, the ambiguous colours), kept in ``eval/`` for the experiment's tables;
- the GMG test's SRG (the main intended level's decorrelated env) with textual goals.

It writes ``levers.json`` (every figure per seed) and ``levers.md``. The run's own data, backbone
and CLIPT are used as they are; a lever that changes them is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import nlgoals_rs
from nlgoals.config import load_file, merge
from nlgoals.experiments.gmg import (
    GMGExperiment,
    _evaluate_policy,
    _evaluate_rewordings,
    _train_policy,
    load_experiment,
    make_suite,
)
from nlgoals.experiments.gmg_tables import mean_se, rewording_table, task_sr_mean
from nlgoals.experiments.stages import log

#: Parts of a GMG experiment a lever may change (the rest belongs to the reused stages).
POLICY_FIELDS = ("train", "rcbc_lr", "seeds", "rewordings")
KIND_MODALITIES = {"gcbc": ("visual", "textual"), "gcbc_mm": ("visual", "textual"), "rcbc": ("reward",)}


def lever_experiment(run: Path, lever: dict) -> GMGExperiment:
    """The run's recorded experiment with ``lever`` on top; refused where the lever reaches a stage
    it would reuse."""
    stray = sorted(set(lever) - set(POLICY_FIELDS))
    if stray:
        raise ValueError(f"a lever may change only {POLICY_FIELDS}; this one changes {stray} (run reproduce gmg)")
    recorded = json.loads((run / "config.json").read_text())
    return load_experiment(recorded["scale"], None, merge(recorded, lever))


def _goal_first(summary: dict) -> float:
    return float(summary["ends"]["goal"])


def score(ev: dict, rewordings: dict | None, main: str) -> dict:
    """The figures of one evaluated policy and modality (module docstring)."""
    tasks = list(ev["tasks"])
    out = {
        "sr": task_sr_mean(ev),
        "goal_first": float(np.mean([_goal_first(ev["tasks"][t]) for t in tasks])),
        "srg": ev["gmg"][main]["decorrelated"]["srg"],
    }
    if rewordings:
        held = rewordings["held_out:all"]
        out["held_out_sr"] = float(np.mean([s["sr"] for s in held["tasks"].values()]))
        out["held_out_goal_first"] = float(np.mean([_goal_first(s) for s in held["tasks"].values()]))
        out["held_out_srg"] = held["gmg"]["srg"]
    return out


def goal_geometry(clipt_path: Path, data: Path, cache: Path) -> dict:
    """How far apart the tasks' goals lie, as the policy sees them on the sphere: per modality, the
    mean cosine between two tasks' mean goals (``between``), of a goal with its own task's mean
    (``within``), and the share of a goal's squared norm that is the common mean (``common``),
    raw and with the training goals' mean subtracted (``centred``). Goals whose tasks differ only
    in a few small coordinates (between near within) give FiLM little to tell them apart by."""
    from nlgoals.train.babyai import GoalTable

    goals = GoalTable(str(clipt_path), str(data), str(cache), progress=False)
    ds = nlgoals_rs.Dataset(str(data))
    info = ds.info()
    train = np.flatnonzero(info["split"] == 0)
    task = info["task"][train]
    out = {}
    for modality in ("visual", "textual"):
        g = goals.spec(torch_ids(train), modality)
        for name, x in (("raw", g), ("centred", g - g.mean(0))):
            x = x / x.norm(dim=-1, keepdim=True)
            means = np.stack([x[task == t].mean(0).numpy() for t in np.unique(task)])
            unit = means / np.linalg.norm(means, axis=-1, keepdims=True)
            cos = unit @ unit.T
            off = cos[~np.eye(len(cos), dtype=bool)]
            within = float(np.mean([(x[task == t].numpy() @ unit[i]).mean() for i, t in enumerate(np.unique(task))]))
            common = float((x.mean(0).norm() ** 2).item())
            out[f"{modality}_{name}"] = {"between": float(off.mean()), "within": within, "common": common}
    return out


def torch_ids(ids):
    import torch

    return torch.from_numpy(np.asarray(ids, dtype=np.int64))


def run_lever(run: Path, lever_file: Path, out: Path, kinds: list[str], *, progress: bool = True) -> dict:
    """Train and score ``kinds`` for each seed under the lever (module docstring)."""
    from nlgoals.eval.gmg import suite_goals
    from nlgoals.train.babyai import load_checkpoint

    run, out = Path(run), Path(out)
    lever = load_file(lever_file)
    exp = lever_experiment(run, lever)
    (out / "eval").mkdir(parents=True, exist_ok=True)
    (out / "lever.json").write_text(json.dumps(lever, indent=1) + "\n")
    cc = run / "data" / "babyai-small"
    clipt = {k: run / "clipt" / k / "clipt.pt" for k in ("1p", "2p")}
    suite = make_suite(exp, nlgoals_rs.Dataset(cc).tasks)
    goals = suite_goals(suite, exp.backbone.frame_size // 8)
    main = suite.intended[0]
    result: dict = {"lever": lever, "run": str(run), "main": main, "kinds": {}}
    result["goal_geometry"] = {
        k: goal_geometry(clipt[k], cc, run / "features") for k in ("2p", "1p") if k == "2p" or "gcbc_mm" in kinds
    }
    for kind in kinds:
        per_seed = []
        for seed in exp.seeds:
            # The policy trains under ``out`` but reads the run's features cache.
            ckpt = _train_policy(exp, out, kind, seed, cc, clipt, progress, run / "features")
            _, _, raw = load_checkpoint(ckpt)
            val = (raw.get("validation") or [{}])[-1]
            entry: dict = {"seed": seed, "epoch_loss": raw.get("epoch_loss")}
            for modality in KIND_MODALITIES[kind]:
                log(f"lever: evaluating {kind} seed {seed} ({modality})")
                ev = _evaluate_policy(suite, goals, ckpt, modality, out / "eval" / f"{kind}-s{seed}-{modality}.json")
                rw = None
                if modality == "textual":
                    path = out / "eval" / f"{kind}-s{seed}-rewordings.json"
                    names = tuple(dict.fromkeys(["held_out:all", *exp.rewordings]))
                    rw = _evaluate_rewordings(suite, goals, ckpt, names, path)
                    entry["rewordings"] = rw
                entry[modality] = {**score(ev, rw, main), "goal_gain": val.get(modality, {}).get("goal_gain")}
                entry.setdefault("eval", {})[modality] = ev
            per_seed.append(entry)
        result["kinds"][kind] = per_seed
    (out / "levers.json").write_text(json.dumps(result, indent=1) + "\n")
    (out / "levers.md").write_text(lever_table(result))
    return result


def lever_table(result: dict) -> str:
    """Markdown: per kind and modality, each figure per seed and as mean ± SE."""
    lines = [
        f"Lever `{json.dumps(result['lever'])}` on the stages of `{result['run']}`.",
        "",
        "Goal geometry (mean cosine between tasks' mean goals / of a goal with its task's mean; share of "
        "the common mean in a unit goal), raw and centred:",
        "",
        *(
            f"- CLIPT-{k.upper()} {m}: between {g['between']:.3f}, within {g['within']:.3f}, common {g['common']:.3f}"
            for k, geo in result.get("goal_geometry", {}).items()
            for m, g in geo.items()
        ),
        "",
        "| policy | goals | figure | per seed | mean ± SE |",
        "|---|---|---|---|---|",
    ]
    for kind, seeds in result["kinds"].items():
        for modality in KIND_MODALITIES[kind]:
            for fig in seeds[0][modality]:
                values = [s[modality][fig] for s in seeds]
                if any(v is None for v in values):
                    continue
                m, se = mean_se(values)
                cells = " / ".join(f"{v:.3f}" for v in values)
                lines.append(f"| {kind} | {modality} | {fig} | {cells} | {m:.3f} ± {se:.3f} |")
    rows = {
        f"{kind} txt": {"eval": [s["eval"]["textual"] for s in seeds], "rewordings": [s["rewordings"] for s in seeds]}
        for kind, seeds in result["kinds"].items()
        if all("rewordings" in s for s in seeds)
    }
    if rows:
        first = next(iter(rows.values()))["eval"][0]
        lines += ["", "Textual goals told in other words:", ""]
        lines.append(rewording_table(rows, {}, list(first["tasks"]), result["main"]))
    return "\n".join(lines) + "\n"


def add_arguments(p) -> None:
    """``nlgoals reproduce gmg-lever`` flags."""
    p.add_argument("--base", required=True, help="a finished reproduce gmg output directory (its stages are reused)")
    p.add_argument(
        "--config", required=True, help="the lever: a JSON file of train / rcbc_lr / seeds / rewordings fields"
    )
    p.add_argument("--out", required=True, help="output directory (policies, eval, levers.json, levers.md)")
    p.add_argument("--kinds", nargs="+", choices=sorted(KIND_MODALITIES), default=["gcbc"])
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(run=_run)


def _run(args) -> int:
    result = run_lever(Path(args.base), Path(args.config), Path(args.out), args.kinds, progress=not args.no_progress)
    print(lever_table(result))
    return 0
