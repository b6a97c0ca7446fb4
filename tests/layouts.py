"""Random world layouts built identically in Minigrid and in nlgoals_rs, for differential tests.

A layout is plain data (so a failing case prints and replays): grid size, objects by position
(each ``(type, colour, state, contents)``), agent pose, carried object and env settings.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import numpy as np
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Ball, Box, Door, Floor, Goal, Key, Lava, Wall
from minigrid.minigrid_env import MiniGridEnv

import nlgoals_rs
from nlgoals_rs import COLOR_TO_IDX, OBJECT_TO_IDX

COLORS = list(COLOR_TO_IDX)
# (type, colour, state, contents); contents is a spec of the same shape or None.
ObjSpec = tuple
CARRYABLE = ("key", "ball", "box")


@dataclass
class Layout:
    """A world state, independent of either implementation."""

    width: int
    height: int
    objects: dict[tuple[int, int], ObjSpec]
    agent_pos: tuple[int, int]
    agent_dir: int
    carrying: ObjSpec | None = None
    max_steps: int = 100
    agent_view_size: int = 7
    see_through_walls: bool = False
    mission: str = "reach the goal"
    extra: dict = field(default_factory=dict)


def random_object(rng: random.Random, allow: tuple[str, ...] | None = None) -> ObjSpec:
    """One object of any type, colour and door state; boxes may hold a key, ball or box."""
    kinds = allow or ("wall", "floor", "door", "key", "ball", "box", "goal", "lava")
    kind = rng.choice(kinds)
    color = rng.choice(COLORS)
    if kind == "lava":
        return ("lava", "red", 0, None)
    if kind == "door":
        return ("door", color, rng.choice(["open", "closed", "locked", "open_locked"]), None)
    if kind == "box":
        contents = rng.choice(
            [
                None,
                None,
                ("key", rng.choice(COLORS), 0, None),
                ("ball", rng.choice(COLORS), 0, None),
                ("box", rng.choice(COLORS), 0, None),
            ]
        )
        return ("box", color, 0, contents)
    if kind == "wall" and rng.random() < 0.7:
        color = "grey"
    return (kind, color, 0, None)


def random_layout(seed: int) -> Layout:
    """A walled world of 5..22 cells a side with random objects, the agent often by a wall."""
    rng = random.Random(seed)
    w, h = rng.randint(5, 22), rng.randint(5, 22)
    density = rng.choice([0.05, 0.15, 0.3, 0.5])
    objects: dict[tuple[int, int], ObjSpec] = {}
    for x in range(w):
        for y in range(h):
            if x in (0, w - 1) or y in (0, h - 1):
                objects[(x, y)] = ("wall", "grey", 0, None)
            elif rng.random() < density:
                objects[(x, y)] = random_object(rng)
    interior = [(x, y) for x in range(1, w - 1) for y in range(1, h - 1)]
    mode = rng.random()
    if mode < 0.3:  # a corner
        pos = rng.choice([(1, 1), (w - 2, 1), (1, h - 2), (w - 2, h - 2)])
    elif mode < 0.6:  # along a wall
        pos = rng.choice([p for p in interior if p[0] in (1, w - 2) or p[1] in (1, h - 2)])
    else:
        pos = rng.choice(interior)
    under = objects.get(pos)
    if under is not None and not can_overlap(under):
        if rng.random() < 0.5:
            objects.pop(pos)
        else:
            objects[pos] = rng.choice(
                [
                    ("door", rng.choice(COLORS), "open", None),
                    ("floor", rng.choice(COLORS), 0, None),
                    ("goal", rng.choice(COLORS), 0, None),
                    ("lava", "red", 0, None),
                ]
            )
    carrying = random_object(rng, CARRYABLE) if rng.random() < 0.4 else None
    view = rng.choice([7, 7, 7, 3, 5, 9, 11])
    return Layout(
        width=w,
        height=h,
        objects=objects,
        agent_pos=pos,
        agent_dir=rng.randrange(4),
        carrying=carrying,
        max_steps=rng.choice([20, 64, 100, 150, 300]),
        agent_view_size=view,
        see_through_walls=rng.random() < 0.1,
    )


def can_overlap(spec: ObjSpec) -> bool:
    kind, _, state, _ = spec
    return kind in ("floor", "goal", "lava") or (kind == "door" and state in ("open", "open_locked"))


# ---------------------------------------------------------------------------------------- Minigrid


def minigrid_object(spec: ObjSpec | None):
    """The Minigrid object for a spec."""
    if spec is None:
        return None
    kind, color, state, contents = spec
    if kind == "wall":
        return Wall(color)
    if kind == "floor":
        return Floor(color)
    if kind == "goal":
        return Goal(color)
    if kind == "lava":
        return Lava()
    if kind == "key":
        return Key(color)
    if kind == "ball":
        return Ball(color)
    if kind == "box":
        return Box(color, contains=minigrid_object(contents))
    if kind == "door":
        if state == "open_locked":  # open_all_doors can leave a door open and locked
            return Door(color, is_open=True, is_locked=True)
        return Door(color, is_open=state == "open", is_locked=state == "locked")
    raise ValueError(kind)


class LayoutEnv(MiniGridEnv):
    """A Minigrid env whose grid is a given layout (objects placed like `put_obj`)."""

    def __init__(self, layout: Layout, **kwargs):
        self.layout = layout
        super().__init__(
            mission_space=MissionSpace(mission_func=lambda: layout.mission),
            width=layout.width,
            height=layout.height,
            max_steps=layout.max_steps,
            agent_view_size=layout.agent_view_size,
            see_through_walls=layout.see_through_walls,
            render_mode="rgb_array",
            **kwargs,
        )

    def _gen_grid(self, width, height):
        self.grid = Grid(width, height)
        for (x, y), spec in self.layout.objects.items():
            self.put_obj(minigrid_object(spec), x, y)
        self.agent_pos = self.layout.agent_pos
        self.agent_dir = self.layout.agent_dir
        self.mission = self.layout.mission


def make_minigrid(layout: Layout) -> LayoutEnv:
    env = LayoutEnv(layout)
    env.reset(seed=0)
    env.carrying = minigrid_object(layout.carrying)
    if env.carrying is not None:
        env.carrying.cur_pos = np.array([-1, -1])
    return env


# --------------------------------------------------------------------------------------- nlgoals_rs


def triple(spec: ObjSpec) -> tuple[int, int, int]:
    kind, color, state, _ = spec
    s = {"open": 0, "open_locked": 0, "closed": 1, "locked": 2}[state] if kind == "door" else 0
    return (OBJECT_TO_IDX[kind], COLOR_TO_IDX[color], s)


def make_ours(layout: Layout) -> nlgoals_rs.GridEnv:
    enc = np.zeros((layout.width, layout.height, 3), dtype=np.uint8)
    enc[:, :, 0] = OBJECT_TO_IDX["empty"]
    contents = {}
    door_flags = {}
    for (x, y), spec in layout.objects.items():
        enc[x, y] = triple(spec)
        if spec[0] == "door" and spec[2] == "open_locked":
            door_flags[(x, y)] = (True, True)
        if spec[0] == "box" and spec[3] is not None:
            contents[(x, y)] = triple(spec[3])
    carrying = triple(layout.carrying) if layout.carrying else None
    carrying_contents = triple(layout.carrying[3]) if layout.carrying and layout.carrying[3] else None
    env = nlgoals_rs.GridEnv.from_encoding(
        enc,
        layout.agent_pos,
        layout.agent_dir,
        carrying=carrying,
        contents=contents,
        carrying_contents=carrying_contents,
        door_flags=door_flags,
        max_steps=layout.max_steps,
        agent_view_size=layout.agent_view_size,
        see_through_walls=layout.see_through_walls,
        mission=layout.mission,
    )
    return env


def minigrid_full_encoding(env: MiniGridEnv) -> np.ndarray:
    """What `FullyObsWrapper` returns as the image."""
    full = env.unwrapped.grid.encode()
    full[env.agent_pos[0], env.agent_pos[1]] = np.array([OBJECT_TO_IDX["agent"], COLOR_TO_IDX["red"], env.agent_dir])
    return full


def carried_triple(env: MiniGridEnv):
    return None if env.carrying is None else tuple(int(v) for v in env.carrying.encode())
