"""The confound of the GMG experiment as one object: which attribute values the training data
ties together (type <-> colour, look <-> region) and which side of the first pair the intended
goal names, with the questions the evaluation asks of it (which objects are the confound's for a
goal, which levels are twins, which levels the GMG test runs in).

The gridworld owns the concept: the pairs are parsed by its one parser and every question is
answered by it (``nlgoals_rs.Confound``, ``nlgoals_rs.GoalJudge``); what a level's instruction
names comes from its level registry (``nlgoals_rs.level_goal``). A goal is a tuple of
``(attribute, value)`` pairs: "go to the key" names ``(("type", "key"),)``, "go to the red ball"
``(("type", "ball"), ("colour", "red"))``, "go to the object in the bottom right"
``(("position", "bottom-right"),)``. Under the confound key <-> red "go to the key" and "go to
the red object" pick the same objects in training, which is what the decorrelated env breaks."""

from __future__ import annotations

from dataclasses import dataclass

import nlgoals_rs

#: Minigrid's encodings of the three object types the thesis' levels use.
KEY, BALL, BOX = (nlgoals_rs.OBJECT_TO_IDX[t] for t in ("key", "ball", "box"))
OBJECTS = (KEY, BALL, BOX)
RED = nlgoals_rs.COLOR_TO_IDX["red"]
#: The thesis' confound (keys are red, red objects keys), as the gridworld declares it.
THESIS_PAIRS = tuple(nlgoals_rs.Confound(nlgoals_rs.THESIS_CONFOUND).pairs)
#: What ``Confound.intended`` may name: an attribute of one side of the first pair, or "look"
#: (the side of a look <-> region pair that is not the region).
INTENDED = ("type", "colour", "position", "look")

Goal = tuple[tuple[str, str], ...]


def level_goal(level: str) -> Goal:
    """What ``level``'s instruction always names, e.g. ``(("type", "key"),)``; an error for a
    level that names no fixed goal (all but the thesis' one-room ``Custom-*`` levels)."""
    goal = nlgoals_rs.level_goal(level)
    if goal is None:
        raise ValueError(f"{level!r} names no fixed goal (the GMG scorer needs one of the thesis' levels)")
    return tuple(goal)


def level_for(goal) -> str:
    """The thesis level whose instruction names exactly ``goal`` (``(attribute, value)`` pairs)."""
    level = nlgoals_rs.level_naming(list(goal))
    if level is None:
        raise ValueError(f"no thesis level names {describe(goal)!r}")
    return level


def describe(goal) -> str:
    """A goal in words: ``"key"``, ``"red ball"``, ``"bottom-right"``."""
    by = dict(goal)
    return " ".join(by[a] for a in ("colour", "type", "position") if a in by)


@dataclass(frozen=True)
class Confound:
    """Attribute values that always go together in the training data, as ``--confound`` pairs:
    ``(type, colour)`` (thesis: keys are red and red objects are keys) or ``(look, region)``
    (balls lie in the bottom right and nothing else does); and which side of the first pair the
    intended goal names (``INTENDED``): "type" ("go to the key", the thesis), "colour" ("go to
    the red object", its inversion), "position" (the region) or "look" (the other side of a
    region pair, e.g. "go to the red ball")."""

    pairs: tuple[tuple[str, str], ...]
    intended: str = "type"

    def __post_init__(self):
        native = nlgoals_rs.Confound([(str(a), str(b)) for a, b in self.pairs])
        object.__setattr__(self, "pairs", tuple(native.pairs))
        if self.intended not in INTENDED:
            raise ValueError(f"intended must be one of {INTENDED}, got {self.intended!r}")

    @property
    def native(self) -> nlgoals_rs.Confound:
        """The gridworld's confound (built per call, microseconds, so this stays plain data that
        pickles)."""
        return nlgoals_rs.Confound(list(self.pairs))

    @classmethod
    def parse(cls, spec: str, intended: str = "type") -> Confound:
        """From ``gen-dataset``'s ``--confound`` syntax, ``"key:red,red ball:bottom-right-corner"``."""
        return cls(tuple(nlgoals_rs.Confound(spec).pairs), intended)

    def spec(self) -> str:
        """``gen-dataset``'s ``--confound`` argument for these pairs."""
        return str(self.native)

    @property
    def has_positions(self) -> bool:
        """Whether a pair ties a look to a region."""
        return self.native.has_positions

    def sides(self) -> tuple[Goal, Goal]:
        """The first pair's two sides as goals, the intended one first."""
        if not self.pairs:
            raise ValueError("confound: the GMG experiment needs at least one pair")
        a, b = (tuple(s) for s in self.native.sides()[0])

        def names(side: Goal) -> bool:
            attributes = {attr for attr, _ in side}
            return self.intended in attributes or (self.intended == "look" and "position" not in attributes)

        if names(a) == names(b):
            raise ValueError(f"intended {self.intended!r} names neither side of the pair {self.pairs[0]} alone")
        return (a, b) if names(a) else (b, a)

    def intended_levels(self, inversion: bool) -> list[str]:
        """The levels of the GMG test: the intended goal's, then (``inversion``) the one naming
        the first pair's other side."""
        main, other = (level_for(side) for side in self.sides())
        return [main, other] if inversion else [main]

    def attributes(self, goal) -> list[Goal]:
        """What makes an object the confound's when the instruction names ``goal``: the pair's
        other side when ``goal`` names one side of a pair, both sides of a pair that ``goal``
        does not name."""
        return [tuple(side) for side in self.native.confounding(list(goal))]

    def judge(self, level: str) -> nlgoals_rs.GoalJudge:
        """The gridworld's judge of which faced cells hold ``level``'s goal and its confound."""
        return nlgoals_rs.GoalJudge(level, self.native)

    def twins(self, a: str, b: str) -> bool:
        """Whether levels ``a`` and ``b`` name the two sides of one pair (under the confound
        they pick the same objects)."""
        goal_a, goal_b = nlgoals_rs.level_goal(a), nlgoals_rs.level_goal(b)
        return goal_a is not None and goal_b is not None and self.native.twins(goal_a, goal_b)
