"""``results.md`` of ``reproduce gmg``: the tables, each with its controls beside it, built from the
figures that also go to ``results.json``.

Inputs: ``rows`` = ``{label: {"seeds": [...], "eval": [per-seed evaluate_suite result],
"validation": [per-seed final validation], "probe": [per-seed probe]}}`` and ``baselines`` =
``{name: evaluate_suite result}``.
"""

from __future__ import annotations

import numpy as np

from nlgoals.eval.gmg import CATEGORIES


def mean_se(values) -> tuple[float, float]:
    """Mean and standard error (nan for a single value)."""
    a = np.asarray(values, dtype=float)
    se = float(a.std(ddof=1) / np.sqrt(len(a))) if len(a) > 1 else float("nan")
    return float(a.mean()), se


def fmt(m: float, s: float = float("nan")) -> str:
    """``m ± s`` (just ``m`` without an error)."""
    return f"{m:.3f} ± {s:.3f}" if np.isfinite(s) else f"{m:.3f}"


def _short(level: str) -> str:
    return level.replace("Custom-GoTo", "").replace("-v0", "")


def _cell(values) -> str:
    return fmt(*mean_se(values))


def task_sr_mean(res: dict) -> float:
    """The verifier's success rate averaged over the training tasks' confounded envs."""
    return float(np.mean([t["sr"] for t in res["tasks"].values()]))


def gmg_table(rows: dict, baselines: dict, level: str, thesis: dict | None = None) -> str:
    """The decorrelated (GMG) and confounded env of ``level``: SRG / SR_IG / SR_CG per policy,
    its controls and the baselines, the thesis' figures beside ours where it has them."""
    thesis = thesis or {}
    out = []
    for env in ("decorrelated", "confounded"):
        out += [
            f"**{_short(level)}, {env} env**",
            "",
            "| policy | SRG | SR_IG | SR_CG | thesis SRG | thesis SR_IG | thesis SR_CG |",
            "|---|---|---|---|---|---|---|",
        ]
        for label, r in rows.items():
            figs = [e["gmg"][level][env] for e in r["eval"]]
            ref = thesis.get((label, env))
            cells = [_cell([f[m] for f in figs]) for m in ("srg", "sr_ig", "sr_cg")]
            refs = [fmt(*t) for t in ref] if ref else ["—"] * 3
            out.append(f"| {label} | " + " | ".join(cells + refs) + " |")
            if level == next(iter(r["eval"][0]["gmg"])):
                for name, ctrl in (
                    ("random goal", "random"),
                    ("paraphrased missions", "paraphrased"),
                    ("another task's goal", "other_task"),
                ):
                    cs = [e["controls"].get(ctrl, {}).get(env) for e in r["eval"]]
                    if all(c is not None for c in cs):
                        cells = [_cell([c[m] for c in cs]) for m in ("srg", "sr_ig", "sr_cg")]
                        out.append(f"| &nbsp;&nbsp;{label}, {name} | " + " | ".join(cells + ["—"] * 3) + " |")
        for name, b in baselines.items():
            f = b["gmg"][level][env]
            cells = [fmt(f[m]) for m in ("srg", "sr_ig", "sr_cg")]
            out.append(f"| *{name}* | " + " | ".join(cells + ["—"] * 3) + " |")
        out.append("")
    return "\n".join(out)


def training_table(rows: dict, baselines: dict, tasks: list[str], main: str) -> str:
    """The training distribution: the verifier's SR in each task's confounded env told its own goal
    and their mean; in ``main``'s env the swapped-goal control (each rollout told another task's
    goal: its SR within the horizon, how often it reaches ``main``'s goal before any object the told
    goal names, and how often the reverse) and the random-goal control's SR. A textual row with
    the paraphrased-missions control is followed by its SR with every task's mission paraphrased."""
    head = [
        "policy",
        *[_short(t) for t in tasks],
        "mean of six",
        f"{_short(main)} told another task: SR",
        f"reaches {_short(main)} before the told object",
        "the told object first",
        "random goal: SR",
    ]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def control_cells(evals: list[dict]) -> list[str]:
        told = [e["controls"].get("other_task", {}).get("confounded") for e in evals]
        rand = [e["controls"].get("random", {}).get("confounded") for e in evals]
        cells = [_cell([c[m] for c in told]) if all(told) else "—" for m in ("sr", "sr_before_told", "told_first")]
        return [*cells, _cell([c["sr"] for c in rand]) if all(rand) else "—"]

    for label, r in rows.items():
        ev = r["eval"]
        cells = [_cell([e["tasks"][t]["sr"] for e in ev]) for t in tasks]
        cells.append(_cell([task_sr_mean(e) for e in ev]))
        out.append(f"| {label} | " + " | ".join(cells + control_cells(ev)) + " |")
        para = [e["controls"].get("paraphrased_tasks") for e in ev]
        if all(p and set(tasks) <= set(p) for p in para):
            cells = [_cell([p[t]["sr"] for p in para]) for t in tasks]
            cells.append(_cell([np.mean([p[t]["sr"] for t in tasks]) for p in para]))
            out.append(f"| &nbsp;&nbsp;{label}, paraphrased missions | " + " | ".join(cells + ["—"] * 4) + " |")
    for name, b in baselines.items():
        cells = [fmt(b["tasks"][t]["sr"]) for t in tasks] + [fmt(task_sr_mean(b))]
        out.append(f"| *{name}* | " + " | ".join(cells + control_cells([b])) + " |")
    return "\n".join(out) + "\n"


def following_table(rows: dict, baselines: dict, tasks: list[str], main: str) -> str:
    """Where rollouts end (GMG protocol) in the six confounded envs, averaged over the tasks, and
    the first object each faces in ``main``'s confounded and decorrelated env."""
    head = ["policy", *(f"ends: {c}" for c in CATEGORIES)]
    head += [f"first faced, confounded: {c}" for c in CATEGORIES[:3]]
    head += [f"first faced, decorrelated: {c}" for c in CATEGORIES[:3]]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def cells_of(evals: list[dict]) -> list[str]:
        cells = [_cell([np.mean([e["tasks"][t]["ends"][c] for t in tasks]) for e in evals]) for c in CATEGORIES]
        for env in ("confounded", "decorrelated"):
            cells += [_cell([e["gmg"][main][env]["first_faced"][c] for e in evals]) for c in CATEGORIES[:3]]
        return cells

    for label, r in rows.items():
        out.append(f"| {label} | " + " | ".join(cells_of(r["eval"])) + " |")
    for name, b in baselines.items():
        out.append(f"| *{name}* | " + " | ".join(cells_of([b])) + " |")
    return "\n".join(out) + "\n"


def task_matrix(rows: dict, baselines: dict, tasks: list[str]) -> str:
    """Per task env (confounded, told its own goal): the fractions of rollouts ending at the goal's
    / the confound's / another object / nothing, mean over seeds, one block of rows per policy."""
    out = ["| policy | env | " + " | ".join(CATEGORIES) + " |", "|---|---|" + "---|" * len(CATEGORIES)]
    for label, r in rows.items():
        for t in tasks:
            cells = [fmt(np.mean([e["tasks"][t]["ends"][c] for e in r["eval"]])) for c in CATEGORIES]
            out.append(f"| {label} | {_short(t)} | " + " | ".join(cells) + " |")
    for name, b in baselines.items():
        for t in tasks:
            cells = [fmt(b["tasks"][t]["ends"][c]) for c in CATEGORIES]
            out.append(f"| *{name}* | {_short(t)} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def validation_table(rows: dict) -> str:
    """Held-out per-step accuracy (first-step accuracy) and NLL with the true, swapped and zero
    goals after the last epoch, and goal_gain."""
    kinds = ("true", "other_episode", "other_task", "zero")
    head = ["policy", *(f"acc {k}" for k in kinds), "first-step acc true / other task", "NLL true", "goal_gain"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, r in rows.items():
        vals = [v[r["val_modality"]] for v in r["validation"] if v]
        if not vals:
            continue
        cells = [_cell([v[k]["acc"] for v in vals]) for k in kinds]
        first = [mean_se([v[k]["acc_first"] for v in vals])[0] for k in ("true", "other_task")]
        cells.append(f"{first[0]:.3f} / {first[1]:.3f}")
        cells.append(_cell([v["true"]["nll"] for v in vals]))
        cells.append(_cell([v["goal_gain"] for v in vals]))
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def probe_table(rows: dict) -> str:
    """Exact-cell accuracy (R^2 of x / y) of linear probes for each target, from the encoder's
    output features and from its keypoints, on each probe's frames (one row per policy kind)."""
    first = next((r["probe"][0] for r in rows.values() if r["probe"]), None)
    if first is None:
        return ""
    columns = [(frames, target) for frames, targets in first.items() for target in targets]
    head = ["policy", "read from", *(f"{frames}: {target}" for frames, target in columns)]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    seen = set()
    for label, r in rows.items():
        if r["policy_kind"] in seen or not r["probe"]:
            continue
        seen.add(r["policy_kind"])
        for source in ("features", "keypoints"):
            cells = []
            for frames, target in columns:
                probes = [p[frames][target][source] for p in r["probe"]]
                r2 = np.mean([p["r2"] for p in probes], axis=0)
                cells.append(f"{np.mean([p['cell'] for p in probes]):.2f} ({r2[0]:.2f} / {r2[1]:.2f})")
            out.append(f"| {label.split(' ')[0]} | {source} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


#: How a rewording is named in the tables.
REWORDING_LABELS = {
    "train_words": "training-side words (what augmentation shows)",
    "paraphrased": "Table 4.8 paraphrases",
    "held_out:all": "held-out words, every part",
    "held_out:object": "held-out object word",
    "held_out:colour": "held-out colour word",
    "held_out:verb": "held-out verb",
    "held_out:frame": "held-out sentence frame",
}


def _goal_first(summary: dict) -> float:
    return float(summary["ends"]["goal"])


def _per_seed(values) -> str:
    return " / ".join(f"{v:.3f}" for v in values)


def rewording_table(rows: dict, baselines: dict, tasks: list[str], main: str) -> str:
    """Textual goals told in other words: per textual policy its missions' figures, then each
    rewording's (``evaluate_rewordings``), over the training tasks whose missions the rewording
    touches: mean SR and goal object first (the share reaching the goal's object before the
    confound's), each per seed and as mean ± SE, and SRG in ``main``'s decorrelated env. The
    scripted goal-blind controls, which never read the mission, give the floor on the same tasks."""
    head = [
        "policy",
        "told",
        "tasks",
        "SR, mean ± SE",
        "SR per seed",
        "goal first, mean ± SE",
        "goal first per seed",
        f"{_short(main)} decorrelated SRG",
    ]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    names: list[str] = []
    for r in rows.values():
        for rw in r.get("rewordings", []):
            names += [n for n in rw if n not in names]
    for label, r in rows.items():
        rws = r.get("rewordings")
        if not rws:
            continue
        ev = r["eval"]
        sr = [task_sr_mean(e) for e in ev]
        first = [float(np.mean([_goal_first(e["tasks"][t]) for t in tasks])) for e in ev]
        srg = [e["gmg"][main]["decorrelated"]["srg"] for e in ev]
        cells = [label, "its missions", str(len(tasks)), _cell(sr), _per_seed(sr), _cell(first), _per_seed(first)]
        out.append("| " + " | ".join([*cells, _cell(srg)]) + " |")
        for name in names:
            parts = [rw.get(name) for rw in rws]
            if not all(parts):
                continue
            done = sorted(parts[0]["tasks"])
            sr = [float(np.mean([p["tasks"][t]["sr"] for t in done])) for p in parts]
            first = [float(np.mean([_goal_first(p["tasks"][t]) for t in done])) for p in parts]
            if not done:
                continue
            srg = [p["gmg"]["srg"] for p in parts if "gmg" in p]
            cells = [f"&nbsp;&nbsp;{label}", REWORDING_LABELS.get(name, name), str(len(done))]
            cells += [_cell(sr), _per_seed(sr), _cell(first), _per_seed(first), _cell(srg) if srg else "—"]
            out.append("| " + " | ".join(cells) + " |")
    for name, b in baselines.items():
        if not name.startswith("goal-blind") and name != "random policy":
            continue
        sr = task_sr_mean(b)
        first = float(np.mean([_goal_first(b["tasks"][t]) for t in tasks]))
        cells = [f"*{name}*", "(reads no mission)", str(len(tasks)), fmt(sr), "—", fmt(first), "—"]
        out.append("| " + " | ".join([*cells, fmt(b["gmg"][main]["decorrelated"]["srg"])]) + " |")
    return "\n".join(out) + "\n"


def ambiguous_colour_table(rows: dict, baselines: dict, tasks: list[str], levels: list[str], goals, split) -> str:
    """The ambiguous-colour test (thesis §4.3.3). Per colour of ``split.ambiguous`` and per textual
    policy: the training tasks whose mission names the colour, told it as the colour itself, as the
    colour's held-out words and as each ambiguous name filed under it: in those tasks' confounded
    envs SR and where rollouts end first (the goal's object, the confound's); in the decorrelated env
    of each of ``levels`` whose mission names the colour, SR_IG / SR_CG / SRG. ``goals(level,
    confounded)`` is a mission of that env. The scripted controls read no mission."""

    def named(mission: str, colour: str) -> bool:
        return colour in mission.split()

    levels = [lv for lv in levels if any(named(goals(lv, False), c) for c in split.ambiguous)]
    head = ["policy", "told", "tasks", "SR", "goal first", "confound first"]
    head += [f"{_short(lv)} decorrelated: {m}" for lv in levels for m in ("SR_IG", "SR_CG", "SRG")]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def seed_means(per_seed: list[list[dict]], f) -> str:
        return _cell([float(np.mean([f(x) for x in seed])) for seed in per_seed])

    for colour, names in split.ambiguous.items():
        mine = [t for t in tasks if named(goals(t, True), colour)]
        gmg = [lv for lv in levels if named(goals(lv, False), colour)]
        if not mine and not gmg:
            continue
        for label, r in rows.items():
            rws = r.get("rewordings")
            if not rws or f"colour_word:{names[0]}" not in rws[0]:
                continue
            told = [
                ("its mission", r["eval"], False),
                ("held-out colour words", [rw.get("held_out:colour") for rw in rws], True),
            ]
            told += [(n, [rw.get(f"colour_word:{n}") for rw in rws], True) for n in names]
            for who, entries, reworded in told:
                if not all(entries):
                    continue
                per_seed = [[e["tasks"][t] for t in mine] for e in entries]
                row = [label if who == "its mission" else f"&nbsp;&nbsp;{label}", who, ", ".join(map(_short, mine))]
                row += [seed_means(per_seed, f) for f in (lambda x: x["sr"], lambda x: x["ends"]["goal"])]
                row.append(seed_means(per_seed, lambda x: x["ends"]["confound"]))
                for lv in levels:
                    if lv not in gmg:
                        row += ["—"] * 3
                        continue
                    sums = [e["gmg_levels"][lv] if reworded else e["gmg"][lv]["decorrelated"] for e in entries]
                    row += [_cell([x[m] for x in sums]) for m in ("sr_ig", "sr_cg", "srg")]
                out.append("| " + " | ".join(row) + " |")
    for name, b in baselines.items():
        row = [f"*{name}*", "(reads no mission)", "—", "—", "—", "—"]
        row += [fmt(b["gmg"][lv]["decorrelated"][m]) for lv in levels for m in ("sr_ig", "sr_cg", "srg")]
        out.append("| " + " | ".join(row) + " |")
    return "\n".join(out) + "\n"


def rewording_examples(rows: dict) -> str:
    """One example per rewording and task: the mission and what the rollout was told."""
    for r in rows.values():
        for rw in r.get("rewordings", []):
            lines = ["| told | task | mission | told as |", "|---|---|---|---|"]
            for name, entry in rw.items():
                for level, (mission, told) in entry["missions"].items():
                    lines.append(f"| {REWORDING_LABELS.get(name, name)} | {_short(level)} | {mission} | {told} |")
            return "\n".join(lines) + "\n"
    return ""
