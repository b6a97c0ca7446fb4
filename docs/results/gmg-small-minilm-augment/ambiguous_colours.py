"""The ambiguous-colour test (thesis §4.3.3) on the three uncentred GCBC policies of the MiniLM +
augmentation levers (seed 1: ``results/lever-minilm-augment-plain``, seeds 2 and 3:
``results/lever-minilm-augment-plain23``): each told its missions with the colour names the word
split files under red and blue, in the colour tasks' confounded envs and the inversion's GMG env.
Writes ``ambiguous-colours.json`` and ``ambiguous-colours.md`` beside this file, with the
scripted controls of ``docs/results/gmg-small.json`` (same envs and seeds).

Run from the repository root, after the two levers: ``python
docs/results/gmg-small-minilm-augment/ambiguous_colours.py``."""

import json
from pathlib import Path

import nlgoals_rs
from nlgoals.eval.gmg import suite_goals
from nlgoals.experiments.gmg import _evaluate_rewordings, make_suite
from nlgoals.experiments.gmg_levers import lever_experiment
from nlgoals.experiments.gmg_tables import ambiguous_colour_table
from nlgoals.rewording import load_split

run = Path("results/gmg-small-minilm-augment")
levers = {1: Path("results/lever-minilm-augment-plain"), 2: Path("results/lever-minilm-augment-plain23")}
levers[3] = levers[2]
here = Path(__file__).parent
split = load_split("babyai")
names = ("held_out:colour", *(f"colour_word:{w}" for ws in split.ambiguous.values() for w in ws))
exp = lever_experiment(run, {"seeds": [1, 2, 3]})
suite = make_suite(exp, nlgoals_rs.Dataset(run / "data" / "babyai-small").tasks)
goals = suite_goals(suite, exp.backbone.frame_size // 8)
evals, rewordings = [], []
for seed, lever in levers.items():
    ckpt = lever / "policies" / f"gcbc-s{seed}" / "checkpoint.pt"
    evals.append(json.loads((lever / "eval" / f"gcbc-s{seed}-textual.json").read_text())["result"])
    print(f"seed {seed}: {ckpt}", flush=True)
    rewordings.append(_evaluate_rewordings(suite, goals, ckpt, names, lever / "eval" / f"gcbc-s{seed}-colours.json"))
rows = {"GCBC txt": {"eval": evals, "rewordings": rewordings}}
# The scripted controls depend on the envs and seeds only, which the committed gmg-small run shares.
baselines = json.loads(Path("docs/results/gmg-small.json").read_text())["baselines"]
table = ambiguous_colour_table(rows, baselines, suite.tasks, suite.intended, lambda lv, c: goals[(lv, c)][2][0], split)
(here / "ambiguous-colours.json").write_text(
    json.dumps({"seeds": list(levers), "rewordings": rewordings, "split": split.sha256}, indent=1) + "\n"
)
(here / "ambiguous-colours.md").write_text(table + "\n")
print(table)
