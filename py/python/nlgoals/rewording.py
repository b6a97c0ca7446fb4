"""Rewording instructions under a declared word split: the held-out-word protocol of both worlds.

A world's split (``configs/words/<world>.json``) lists, for each expression an instruction may
contain, the substitutes training may use (``train``: paraphrase augmentation) and those no stage
ever sees (``held_out``: told only at evaluation), grouped by the part of the instruction they
reword (``object``, ``colour``, ``verb``), plus sentence frames that wrap the whole instruction
(``{s}``). The split is data, not code, and ``WordSplit.record()`` is what a results file keeps.

``reword(text, rng, side, parts)`` rewrites every expression of the chosen parts:

- ``side="train"``: each expression becomes a uniform draw among itself and its training
  substitutes, and the frame among the identity and the training frames (what augmentation shows);
- ``side="held_out"``: each expression becomes one of its held-out substitutes and the sentence
  goes into a held-out frame; the original is never kept, so every reworded part is unseen.

Words are matched whole and case-insensitively, longest expression first (``"pick up"`` before
``"pick"``); punctuation and the other words stay as they are.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import re
from dataclasses import dataclass
from importlib import resources

import numpy as np

#: The parts a rewording may touch, in the order results list them.
PARTS = ("object", "colour", "verb", "frame")
#: The two sides of a split.
SIDES = ("train", "held_out")
#: The worlds that declare a split.
WORLDS = ("babyai", "tabletop")

_WORD = re.compile(r"[A-Za-z]+")


def words(text: str) -> list[str]:
    """Lower-cased words of ``text`` (punctuation and apostrophes split off)."""
    return [w.lower() for w in _WORD.findall(text)]


@dataclass(frozen=True)
class WordSplit:
    """One world's declared split (see the module docstring)."""

    world: str
    #: part -> expression -> side -> substitutes.
    parts: dict
    #: side -> frame templates holding ``{s}``.
    frames: dict
    #: sha256 of the file's bytes, so a results file names the exact split it used.
    sha256: str
    #: colour expression -> colour names near it and another colour (the ambiguous-colour test;
    #: on neither side of the split).
    ambiguous: dict = dataclasses.field(default_factory=dict)

    @classmethod
    def from_json(cls, text: str, source: str = "<split>") -> WordSplit:
        """Parse and check a split; errors name ``source`` and the field at fault."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"{source}: not JSON ({e})") from None
        for key in ("world", "parts", "frames"):
            if key not in data:
                raise ValueError(f"{source}: missing field {key!r}")
        parts: dict = {}
        for part, table in data["parts"].items():
            if part not in PARTS or part == "frame":
                raise ValueError(f"{source}: parts.{part}: unknown part (one of {PARTS[:-1]})")
            parts[part] = {}
            for expr, sides in table.items():
                where = f"{source}: parts.{part}.{expr!r}"
                if set(sides) != set(SIDES):
                    raise ValueError(f"{where}: needs exactly the sides {SIDES}, has {sorted(sides)}")
                if not sides["held_out"]:
                    raise ValueError(f"{where}: held_out is empty (every expression needs an unseen substitute)")
                parts[part][expr.lower()] = {s: tuple(x.lower() for x in sides[s]) for s in SIDES}
        frames = {}
        for side in SIDES:
            templates = data["frames"].get(side)
            if not templates:
                raise ValueError(f"{source}: frames.{side} is missing or empty")
            for t in templates:
                if t.count("{s}") != 1:
                    raise ValueError(f"{source}: frames.{side}: {t!r} must hold '{{s}}' exactly once")
            frames[side] = tuple(templates)
        ambiguous = {}
        colours = parts.get("colour", {})
        for colour, names in data.get("ambiguous_colours", {}).items():
            if colour == "about":
                continue
            if colour not in colours:
                raise ValueError(f"{source}: ambiguous_colours.{colour}: not a colour expression of parts.colour")
            ambiguous[colour] = tuple(n.lower() for n in names)
        split = cls(data["world"], parts, frames, hashlib.sha256(text.encode()).hexdigest(), ambiguous)
        split.check_disjoint(source)
        on_a_side = split.words("train") | split.words("held_out") | set(colours)
        for colour, names in ambiguous.items():
            clash = sorted(set(names) & on_a_side)
            if clash:
                raise ValueError(f"{source}: ambiguous_colours.{colour}: {clash} are on a side of the split")
        return split

    def check_disjoint(self, source: str = "<split>", seen: frozenset[str] = frozenset()) -> None:
        """Every held-out substitute and frame holds a word that is on no training side (nor in
        ``seen``, e.g. the world's training instructions), and none is also a training substitute."""
        seen = self.words("train") | seen
        for part, table in self.parts.items():
            for expr, sides in table.items():
                for sub in sides["held_out"]:
                    if sub == expr or sub in sides["train"]:
                        raise ValueError(f"{source}: parts.{part}.{expr!r}: {sub!r} is on both sides")
                    if not set(words(sub)) - seen:
                        raise ValueError(f"{source}: parts.{part}.{expr!r}: every word of {sub!r} is seen in training")
        for t in self.frames["held_out"]:
            if not set(words(t.replace("{s}", ""))) - seen:
                raise ValueError(f"{source}: frames.held_out: every word of {t!r} is seen in training")

    def words(self, side: str) -> frozenset[str]:
        """Every word of ``side``'s substitutes and frames (``"train"`` includes the expressions)."""
        if side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, got {side!r}")
        out: set[str] = set()
        for table in self.parts.values():
            for expr, sides in table.items():
                if side == "train":
                    out.update(words(expr))
                for sub in sides[side]:
                    out.update(words(sub))
        for t in self.frames[side]:
            out.update(words(t.replace("{s}", "")))
        return frozenset(out)

    def record(self) -> dict:
        """The split as a results file keeps it (the declared data and its digest)."""
        return {
            "world": self.world,
            "sha256": self.sha256,
            "parts": self.parts,
            "frames": self.frames,
            "ambiguous_colours": self.ambiguous,
        }

    @functools.cached_property
    def _patterns(self) -> dict[str, re.Pattern]:
        out = {}
        for part, table in self.parts.items():
            exprs = sorted(table, key=lambda e: (-len(e.split()), e))
            alternation = "|".join(r"\s+".join(map(re.escape, e.split())) for e in exprs)
            out[part] = re.compile(rf"(?<![A-Za-z])(?:{alternation})(?![A-Za-z])", re.IGNORECASE)
        return out

    def reword(self, text: str, rng: np.random.Generator, side: str, parts=PARTS) -> str:
        """``text`` with the chosen ``parts`` reworded from ``side`` (module docstring)."""
        if side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, got {side!r}")
        unknown = set(parts) - set(PARTS)
        if unknown:
            raise ValueError(f"unknown parts {sorted(unknown)}; parts are {PARTS}")
        # Draws in a fixed part order, so a rewording is a function of (text, rng state, side, parts).
        for part in PARTS[:-1]:
            if part not in parts or part not in self.parts:
                continue
            table = self.parts[part]

            def swap(m: re.Match, table=table) -> str:
                expr = " ".join(m.group(0).lower().split())
                subs = table[expr][side]
                options = (expr, *subs) if side == "train" else subs
                return options[int(rng.integers(len(options)))]

            text = self._patterns[part].sub(swap, text)
        if "frame" in parts:
            frames = ("{s}", *self.frames["train"]) if side == "train" else self.frames["held_out"]
            text = frames[int(rng.integers(len(frames)))].replace("{s}", text)
        return text

    def touches(self, text: str, part: str) -> bool:
        """Whether ``text`` holds an expression of ``part`` (a frame touches every text)."""
        if part == "frame":
            return True
        return part in self.parts and self._patterns[part].search(text) is not None

    def recolour(self, text: str, name: str) -> str:
        """``text`` with its colour word told as the ambiguous colour ``name`` (the colour it is
        filed under in ``ambiguous``; other colours stay)."""
        colour = next((c for c, names in self.ambiguous.items() if name in names), None)
        if colour is None:
            raise ValueError(f"{name!r} is not an ambiguous colour of the split ({self.ambiguous})")
        return re.sub(rf"(?<![A-Za-z]){re.escape(colour)}(?![A-Za-z])", name, text, flags=re.IGNORECASE)

    def ambiguous_touches(self, text: str, name: str) -> bool:
        """Whether ``text`` names the colour that ``name`` is filed under."""
        return self.recolour(text, name) != text


def text_seed(text: str) -> int:
    """A stable 63-bit number of ``text`` (rewordings are seeded by it, not by Python's ``hash``)."""
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1


def variants(split: WordSplit, text: str, k: int, seed: int) -> list[str]:
    """``text`` and ``k - 1`` training-side rewordings of it (all parts), drawn from a stream of
    (``seed``, ``text``): the augmentation bank's row of one instruction (row 0 is the original)."""
    rng = np.random.default_rng([seed, text_seed(text)])
    return [text] + [split.reword(text, rng, "train") for _ in range(k - 1)]


def held_out(split: WordSplit, text: str, seed: int, part: str) -> str:
    """``text`` with ``part`` (or ``"all"``: every part) reworded from the held-out side, drawn
    from a stream of (``seed``, ``text``): what an evaluation rollout with env seed ``seed`` is told."""
    parts = PARTS if part == "all" else (part,)
    return split.reword(text, np.random.default_rng([seed, text_seed(text)]), "held_out", parts)


@functools.cache
def load_split(world: str) -> WordSplit:
    """The declared split of ``world`` (``"babyai"`` or ``"tabletop"``), shipped in ``nlgoals.configs``."""
    if world not in WORLDS:
        raise ValueError(f"world must be one of {WORLDS}, got {world!r}")
    path = resources.files("nlgoals").joinpath("configs", "words", f"{world}.json")
    split = WordSplit.from_json(path.read_text(), f"configs/words/{world}.json")
    if split.world != world:
        raise ValueError(f"configs/words/{world}.json: world is {split.world!r}")
    return split
