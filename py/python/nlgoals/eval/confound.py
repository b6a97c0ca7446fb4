"""The confound of the GMG experiment as one object: which (type, colour) pairs the training data
ties together and which attribute of the first pair the intended goal names, with the questions
the evaluation asks of it (which objects are the confound's for a goal, which levels are twins,
which levels the GMG test runs in).

The thesis' one-room levels (``LEVEL_GOALS``) each name one attribute: "go to the key" names the
type ``key``, "go to the red object" the colour ``red``. Under the confound key <-> red the two
pick the same objects in training, which is what the decorrelated env breaks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import nlgoals_rs

#: Minigrid's encodings of the three object types the thesis' levels use.
KEY, BALL, BOX = (nlgoals_rs.OBJECT_TO_IDX[t] for t in ("key", "ball", "box"))
OBJECTS = (KEY, BALL, BOX)
RED = nlgoals_rs.COLOR_TO_IDX["red"]
#: The attributes an instruction can name, and their column in a cell's encoding.
ATTRIBUTES = {"type": 0, "colour": 1}

#: The thesis' one-room levels and the attribute their instruction names.
LEVEL_GOALS = {
    "Custom-GoToObjK-v0": ("type", "key"),
    "Custom-GoToObjBx-v0": ("type", "box"),
    "Custom-GoToObjBl-v0": ("type", "ball"),
    "Custom-GoToColorR-v0": ("colour", "red"),
    "Custom-GoToColorG-v0": ("colour", "green"),
    "Custom-GoToColorB-v0": ("colour", "blue"),
}


def level_for(attribute: str, value: str) -> str:
    """The thesis level whose instruction names ``attribute`` ("type"/"colour") = ``value``."""
    for level, goal in LEVEL_GOALS.items():
        if goal == (attribute, value):
            return level
    choices = sorted(v for a, v in LEVEL_GOALS.values() if a == attribute)
    raise ValueError(f"no thesis level names {attribute} {value!r}; choose one of {choices}")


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
        object.__setattr__(self, "pairs", tuple((str(t), str(c)) for t, c in self.pairs))
        if self.intended not in ATTRIBUTES:
            raise ValueError(f"intended must be 'type' or 'colour', got {self.intended!r}")

    @classmethod
    def parse(cls, spec: str, intended: str = "type") -> Confound:
        """From ``gen-dataset``'s ``--confound`` syntax, ``"key:red,ball:green"``."""
        pairs = []
        for part in spec.split(","):
            bits = part.strip().split(":")
            if len(bits) != 2 or not all(bits):
                raise ValueError(f"--confound: {part!r} is not type:colour (e.g. key:red)")
            pairs.append((bits[0], bits[1]))
        return cls(tuple(pairs), intended)

    def spec(self) -> str:
        """``gen-dataset``'s ``--confound`` argument for these pairs."""
        return ",".join(f"{t}:{c}" for t, c in self.pairs)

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
        attribute, value = goal
        out: list[tuple[str, str]] = []
        for t, c in self.pairs:
            if attribute == "type" and value == t:
                out.append(("colour", c))
            elif attribute == "colour" and value == c:
                out.append(("type", t))
            else:
                out += [("type", t), ("colour", c)]
        return out

    def matches(self, cells: np.ndarray, goal: tuple[str, str]) -> np.ndarray:
        """(N,) whether each faced cell (Minigrid encodings (N, 3)) holds an object with one of
        the confound's ``attributes(goal)`` (a goal object included: in the confounded env the
        red key is both)."""
        tests = [(ATTRIBUTES[a], encoding(a, v)) for a, v in self.attributes(goal)]
        has = np.logical_or.reduce([cells[:, column] == index for column, index in tests])
        return np.isin(cells[:, 0], OBJECTS) & has

    def twins(self, a: str, b: str) -> bool:
        """Whether levels ``a`` and ``b`` name the two attributes of one pair (under the confound
        they pick the same objects)."""
        sides = [{("type", t), ("colour", c)} for t, c in self.pairs]
        return a in LEVEL_GOALS and b in LEVEL_GOALS and {LEVEL_GOALS[a], LEVEL_GOALS[b]} in sides
