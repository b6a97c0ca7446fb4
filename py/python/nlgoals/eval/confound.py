"""The confound of the GMG experiment as one object: which (type, colour) pairs the training data
ties together and which attribute of the first pair the intended goal names, with the questions
the evaluation asks of it (which objects are the confound's for a goal, which levels are twins,
which levels the GMG test runs in).

The gridworld owns the concept: the pairs are parsed by its one parser and every question is
answered by it (``nlgoals_rs.Confound``); what a level's instruction names comes from its level
registry (``nlgoals_rs.level_goal``). The thesis' one-room levels each name one attribute: "go to
the key" names the type ``key``, "go to the red object" the colour ``red``. Under the confound
key <-> red the two pick the same objects in training, which is what the decorrelated env breaks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import nlgoals_rs

#: Minigrid's encodings of the three object types the thesis' levels use.
KEY, BALL, BOX = (nlgoals_rs.OBJECT_TO_IDX[t] for t in ("key", "ball", "box"))
OBJECTS = (KEY, BALL, BOX)
RED = nlgoals_rs.COLOR_TO_IDX["red"]
#: The thesis' confound (keys are red, red objects keys), as the gridworld declares it.
THESIS_PAIRS = tuple(nlgoals_rs.Confound(nlgoals_rs.THESIS_CONFOUND).pairs)
#: The attributes an instruction can name, and their column in a cell's encoding.
ATTRIBUTES = {"type": 0, "colour": 1}


def level_goal(level: str) -> tuple[str, str]:
    """What ``level``'s instruction always names, ``("type", "key")`` or ``("colour", "red")``;
    an error for a level that names no fixed attribute (all but the thesis' one-room levels)."""
    goal = nlgoals_rs.level_goal(level)
    if goal is None:
        raise ValueError(f"{level!r} names no fixed type or colour (the GMG scorer needs one of the thesis' levels)")
    return goal


def level_for(attribute: str, value: str) -> str:
    """The thesis level whose instruction names ``attribute`` ("type"/"colour") = ``value``."""
    level = nlgoals_rs.level_naming(attribute, value)
    if level is None:
        raise ValueError(f"no thesis level names {attribute} {value!r}")
    return level


def encoding(attribute: str, value: str) -> int:
    """Minigrid's index of a type or colour name; unknown names are an error naming them."""
    table = nlgoals_rs.OBJECT_TO_IDX if attribute == "type" else nlgoals_rs.COLOR_TO_IDX
    if value not in table:
        raise ValueError(f"unknown {attribute} {value!r}")
    return table[value]


@dataclass(frozen=True)
class Confound:
    """(type, colour) pairs that always go together in the training data (thesis: keys are red
    and red objects are keys), and which attribute of the first pair the intended goal names:
    "type" ("go to the key", the thesis) or "colour" ("go to the red object", its inversion)."""

    pairs: tuple[tuple[str, str], ...]
    intended: str = "type"

    def __post_init__(self):
        native = nlgoals_rs.Confound([(str(a), str(b)) for a, b in self.pairs])
        object.__setattr__(self, "pairs", tuple(native.pairs))
        if self.intended not in ATTRIBUTES:
            raise ValueError(f"intended must be 'type' or 'colour', got {self.intended!r}")

    @property
    def _native(self) -> nlgoals_rs.Confound:
        # Built per call (microseconds), so the dataclass stays plain data that pickles.
        return nlgoals_rs.Confound(list(self.pairs))

    @classmethod
    def parse(cls, spec: str, intended: str = "type") -> Confound:
        """From ``gen-dataset``'s ``--confound`` syntax, ``"key:red,ball:green"``."""
        return cls(tuple(nlgoals_rs.Confound(spec).pairs), intended)

    def spec(self) -> str:
        """``gen-dataset``'s ``--confound`` argument for these pairs."""
        return str(self._native)

    def intended_levels(self, inversion: bool) -> list[str]:
        """The levels of the GMG test: the intended goal's, then (``inversion``) the one naming
        the first pair's other attribute."""
        if not self.pairs:
            raise ValueError("confound: the GMG experiment needs at least one (type, colour) pair")
        t, c = self.pairs[0]
        by_type, by_colour = level_for("type", t), level_for("colour", c)
        main, other = (by_type, by_colour) if self.intended == "type" else (by_colour, by_type)
        return [main, other] if inversion else [main]

    def attributes(self, goal: tuple[str, str]) -> list[tuple[str, str]]:
        """The (attribute, value)s that make an object the confound's when the instruction names
        ``goal``: the pair's other attribute when ``goal`` names one side of a pair, both sides of
        a pair that ``goal`` does not name."""
        return self._native.confounding(tuple(goal))

    def matches(self, cells: np.ndarray, goal: tuple[str, str]) -> np.ndarray:
        """(N,) whether each faced cell (Minigrid encodings (N, 3)) holds an object with one of
        the confound's ``attributes(goal)`` (a goal object included: in the confounded env the
        red key is both)."""
        return self._native.matches(tuple(goal), np.ascontiguousarray(cells, dtype=np.uint8))

    def twins(self, a: str, b: str) -> bool:
        """Whether levels ``a`` and ``b`` name the two attributes of one pair (under the confound
        they pick the same objects)."""
        goal_a, goal_b = nlgoals_rs.level_goal(a), nlgoals_rs.level_goal(b)
        return goal_a is not None and goal_b is not None and self._native.twins(goal_a, goal_b)
