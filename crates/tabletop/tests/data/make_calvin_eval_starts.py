"""Write CALVIN's evaluation starts for the Rust tests: `calvin_eval_starts.csv` and `calvin_eval_chains.csv`.

Run once from the repository root (``.venv/bin/python crates/tabletop/tests/data/make_calvin_eval_starts.py``);
the files are committed. They come from ``nlgoals.eval.chains``, which reproduces CALVIN's 1000
long-horizon chains and its 192 start layouts exactly (``tests/test_chains.py``).

- ``calvin_eval_starts.csv``: one row per symbolic start state, in CALVIN's order (the row is the
  state's index): its symbolic values, then ``physical_start``'s robot_obs (15) and scene_obs (24),
  written with Python's shortest round-trip ``repr`` (Rust's ``f64`` parser reads them back exactly).
- ``calvin_eval_chains.csv``: one row per chain, in CALVIN's evaluation order: the start's row and
  the chain's five task names.
"""

from __future__ import annotations

import csv
from pathlib import Path

from nlgoals.eval import chains

HERE = Path(__file__).resolve().parent
SYMBOLIC = ("led", "lightbulb", "slider", "drawer", "red_block", "blue_block", "pink_block")


def main() -> None:
    states = chains.symbolic_start_states()
    index = {tuple(s.values()): i for i, s in enumerate(states)}
    with open(HERE / "calvin_eval_starts.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["start", *SYMBOLIC, *(f"robot_obs_{i}" for i in range(15)), *(f"scene_obs_{i}" for i in range(24))])
        for i, s in enumerate(states):
            robot, scene = chains.physical_start(s)
            w.writerow([i, *(s[k] for k in SYMBOLIC), *map(repr, robot.tolist()), *map(repr, scene.tolist())])
    with open(HERE / "calvin_eval_chains.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["chain", "start", *(f"task_{k}" for k in range(chains.CHAIN_LENGTH))])
        for n, (state, seq) in enumerate(chains.sample_sequences(chains.NUM_SEQUENCES)):
            w.writerow([n, index[tuple(state.values())], *seq])


if __name__ == "__main__":
    main()
