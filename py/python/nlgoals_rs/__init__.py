"""Minigrid-exact BabyAI gridworld in Rust (native module of the nlgoals toolkit).

Positions are ``(x, y)`` with y growing down; encodings are Minigrid's ``(type, colour, state)``
triples laid out ``[x][y][channel]``. See ``GridEnv``, ``VecEnv`` and ``Rng``; ``Dataset`` reads
generated demonstrations (``gen-dataset``, ``python -m nlgoals.gen``). The CALVIN-like tabletop is
``TabletopEnv`` / ``TabletopVecEnv`` (its oracle through ``TabletopSnapshot`` and ``tabletop_tasks``);
``TabletopDataset`` reads its generated play and language windows. ``Confound`` is the gridworld's
confound (its pairs and the scorer's questions), ``GoalJudge`` which faced cells hold a level's goal
and its confound's, ``level_goal`` what a level's instruction names.
"""

from ._native import (
    THESIS_CONFOUND,
    BotError,
    Confound,
    Dataset,
    DatasetError,
    GoalJudge,
    GridEnv,
    Rng,
    TabletopDataset,
    TabletopEnv,
    TabletopSnapshot,
    TabletopVecEnv,
    VecEnv,
    __version__,
    finalize_dataset,
    gen_dataset_main,
    generate_dataset,
    import_babyai_dataset,
    level_goal,
    level_ids,
    level_naming,
    make,
    paraphrase_mission,
    parse_gen_args,
    part_shards,
    render_tile,
    solve_seeds,
    tabletop_instructions,
    tabletop_tasks,
)

#: Minigrid's ``OBJECT_TO_IDX``.
OBJECT_TO_IDX = {
    "unseen": 0,
    "empty": 1,
    "wall": 2,
    "floor": 3,
    "door": 4,
    "key": 5,
    "ball": 6,
    "box": 7,
    "goal": 8,
    "lava": 9,
    "agent": 10,
}
#: Minigrid's ``COLOR_TO_IDX``.
COLOR_TO_IDX = {"red": 0, "green": 1, "blue": 2, "purple": 3, "yellow": 4, "grey": 5}
#: Minigrid's ``STATE_TO_IDX`` (door states).
STATE_TO_IDX = {"open": 0, "closed": 1, "locked": 2}
#: Minigrid's ``COLOR_NAMES``: sorted, the order random colour draws index.
COLOR_NAMES = sorted(COLOR_TO_IDX)
#: Action indices.
ACTIONS = {"left": 0, "right": 1, "forward": 2, "pickup": 3, "drop": 4, "toggle": 5, "done": 6}

__all__ = [
    "ACTIONS",
    "COLOR_NAMES",
    "COLOR_TO_IDX",
    "OBJECT_TO_IDX",
    "STATE_TO_IDX",
    "THESIS_CONFOUND",
    "BotError",
    "Confound",
    "Dataset",
    "DatasetError",
    "GoalJudge",
    "GridEnv",
    "Rng",
    "TabletopDataset",
    "TabletopEnv",
    "TabletopSnapshot",
    "TabletopVecEnv",
    "VecEnv",
    "__version__",
    "finalize_dataset",
    "gen_dataset_main",
    "generate_dataset",
    "import_babyai_dataset",
    "level_goal",
    "level_ids",
    "level_naming",
    "make",
    "paraphrase_mission",
    "parse_gen_args",
    "part_shards",
    "render_tile",
    "solve_seeds",
    "tabletop_instructions",
    "tabletop_tasks",
]

try:  # Gymnasium is optional: register `nlgoals/<level id>` and `nlgoals/Tabletop-v0` when it is installed.
    from . import gymnasium_env as _gymnasium_env
except ImportError:  # pragma: no cover - exercised only without gymnasium
    pass
else:
    _gymnasium_env.register_all()
