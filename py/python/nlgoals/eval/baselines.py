"""Scripted goal-blind policies: what a policy that never reads its goal can score in the GMG
evaluation's envs (the controls beside every learned row; the uniform random policy and the bot
are in ``nlgoals.eval.gmg``).

Each one picks an object from the scene alone, at the start, and walks to face it by a shortest
path (turns and forward steps; objects and walls block), then stays there:

- ``random_object``: one of the scene's objects, uniformly (seeded by the env seed): the chance
  level of a policy that navigates well and ignores its goal;
- ``majority``: the object sharing its type or its colour with the most other objects, a policy
  that follows what the scene has most of (under key<->red the key shares nothing, so it is
  almost never picked);
- ``singled_out``: the object that the most of the training instructions (by default the six
  of BabyAISmall, "go to the key", ..., "go to the blue object") single out in this scene, the
  best guess of the goal without reading it. Under key<->red every red key is singled out twice
  (as the key and as the red object), so this one solves the confounded GoToObjK env without
  its goal.

Ties go to the object with the shorter path, then to the first in column-major scan order.
"""

from __future__ import annotations

from collections import deque

import numpy as np

import nlgoals_rs
from nlgoals.eval.confound import OBJECTS, Confound
from nlgoals.eval.gmg import DONE, STEPS_XY, Actor, GMGEvalConfig

RULES = ("random_object", "majority", "singled_out")
LEFT, RIGHT, FORWARD = 0, 1, 2
#: The training tasks ``singled_out`` asks by default: BabyAISmall's six.
SMALL_TASKS = (
    "Custom-GoToObjK-v0",
    "Custom-GoToObjBx-v0",
    "Custom-GoToObjBl-v0",
    "Custom-GoToColorR-v0",
    "Custom-GoToColorG-v0",
    "Custom-GoToColorB-v0",
)
EMPTY = nlgoals_rs.OBJECT_TO_IDX["empty"]


def shortest_plan(grid: np.ndarray, pos: tuple[int, int], direction: int, target: tuple[int, int]) -> list[int] | None:
    """The shortest action sequence (left/right/forward) after which the agent faces ``target``,
    on a ``(width, height, 3)`` encoding where only empty cells can be entered; None if none."""
    start = (int(pos[0]), int(pos[1]), int(direction))
    parents: dict = {start: None}
    queue = deque([start])
    while queue:
        x, y, d = state = queue.popleft()
        if (x + STEPS_XY[d][0], y + STEPS_XY[d][1]) == tuple(target):
            plan = []
            while parents[state] is not None:
                state, action = parents[state]
                plan.append(action)
            return plan[::-1]
        dx, dy = STEPS_XY[d]
        moves = [((x, y, (d - 1) % 4), LEFT), ((x, y, (d + 1) % 4), RIGHT)]
        nx, ny = x + dx, y + dy
        if 0 <= nx < grid.shape[0] and 0 <= ny < grid.shape[1] and grid[nx, ny, 0] == EMPTY:
            moves.append(((nx, ny, d), FORWARD))
        for nxt, action in moves:
            if nxt not in parents:
                parents[nxt] = (state, action)
                queue.append(nxt)
    return None


def objects_of(grid: np.ndarray) -> list[tuple[tuple[int, int], np.ndarray]]:
    """(cell, (type, colour, state)) of every key, ball and box, in column-major scan order."""
    cells = np.argwhere(np.isin(grid[..., 0], OBJECTS))
    return [((int(x), int(y)), grid[x, y]) for x, y in cells]


def choose(
    rule: str, grid: np.ndarray, plans: list[list[int] | None], seed: int = 0, tasks: tuple = SMALL_TASKS
) -> int:
    """The index (into ``objects_of(grid)``) of the object ``rule`` picks; ``plans`` are the paths
    to each (None: unreachable, never picked); ``seed`` draws ``random_object``'s pick; ``tasks``
    are the training levels whose instructions ``singled_out`` asks."""
    objs = objects_of(grid)
    if rule == "singled_out" and objs:
        cells = np.stack([enc for _, enc in objs]).astype(np.uint8)
        positions = np.array([cell for cell, _ in objs], np.int64)
        none = nlgoals_rs.Confound("none")
        named = [nlgoals_rs.GoalJudge(t, none).goal_at(cells, positions) for t in tasks]
    scores = []
    for i, (_, enc) in enumerate(objs):
        if rule == "random_object":
            score = 0
        elif rule == "majority":
            score = sum(1 for j, (_, o) in enumerate(objs) if j != i and (o[0] == enc[0] or o[1] == enc[1]))
        elif rule == "singled_out":
            score = sum(int(hit[i] and hit.sum() == 1) for hit in named)
        else:
            raise ValueError(f"goal-blind rule must be one of {RULES}, got {rule!r}")
        scores.append(score)
    reachable = [i for i, p in enumerate(plans) if p is not None]
    if not reachable:
        return -1
    if rule == "random_object":
        return reachable[int(np.random.default_rng(seed).integers(len(reachable)))]
    return min(reachable, key=lambda i: (-scores[i], len(plans[i]), i))


class GoalBlindActor(Actor):
    """Walks to the object ``rule`` picks (see the module doc), then keeps still (``done``)."""

    def __init__(
        self, rule: str, config: GMGEvalConfig, seeds: list[int], level: str | None = None, tasks: tuple = SMALL_TASKS
    ):
        if rule not in RULES:
            raise ValueError(f"goal-blind rule must be one of {RULES}, got {rule!r}")
        self.rule, self.config, self.seeds, self.level = rule, config, seeds, level or config.level
        self.tasks = tuple(tasks)
        self.plans: list[list[int]] = []

    def begin(self, vec, rows):
        self.plans = []
        for i in rows:
            env = nlgoals_rs.make(
                self.level,
                seed=int(self.seeds[i]),
                confound=list(Confound(self.config.confound).pairs),
                decorrelate=not self.config.confounded,
                decorrelation=self.config.decorrelation,
            )
            grid = env.grid_encoding()
            objs = objects_of(grid)
            paths = [shortest_plan(grid, env.agent_pos, env.agent_dir, cell) for cell, _ in objs]
            pick = choose(self.rule, grid, paths, seed=int(self.seeds[i]), tasks=self.tasks)
            self.plans.append(paths[pick] if pick >= 0 else [])

    def act(self, vec, obs, t, active):
        return np.array([self.plans[i][t] if t < len(self.plans[i]) else DONE for i in active], np.int64)
