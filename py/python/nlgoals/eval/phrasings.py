"""Instructions in words training never used: the unseen-phrasing evaluation (after thesis §4.3.2,
Table 4.8, whose synonym substitutions probe whether a policy follows the meaning of an
instruction or its surface form).

Tabletop: each task's held-out instruction with every content word replaced by a synonym that
occurs in none of the 34 tasks' training instructions (function words such as "the", "it", "into"
stay). A text side trained on our instructions alone maps these words to ``<unk>`` or to
embeddings training never moved; a pre-trained sentence encoder knows them.

BabyAI: the thesis' own substitutions (``gen-dataset --paraphrase``; verbs, colours, objects),
applied to evaluation missions by ``nlgoals_rs.paraphrase_mission``.
"""

from __future__ import annotations

import functools
import re

import nlgoals_rs

#: Held-out instructions' content words -> synonyms absent from every training instruction.
SYNONYMS = {
    "block": "brick",
    "blocks": "bricks",
    "blue": "navy",
    "break": "split",
    "bulb": "globe",
    "button": "pushbutton",
    "cabinet": "closet",
    "clockwise": "sunwise",
    "counterclockwise": "widdershins",
    "dark": "unlit",
    "door": "hatch",
    "drawer": "tray",
    "get": "bring",
    "goes": "travels",
    "grab": "clutch",
    "grasping": "gripping",
    "green": "emerald",
    "hand": "palm",
    "handle": "grip",
    "hit": "tap",
    "left": "leftward",
    "lift": "hoist",
    "lifting": "hoisting",
    "light": "beacon",
    "lights": "brightens",
    "make": "form",
    "move": "carry",
    "pick": "scoop",
    "pink": "magenta",
    "pull": "tug",
    "push": "thrust",
    "putting": "setting",
    "reach": "stretch",
    "red": "scarlet",
    "right": "rightward",
    "sliding": "gliding",
    "stack": "heap",
    "switch": "toggle",
    "table": "counter",
    "take": "seize",
    "turns": "flicks",
    "twist": "wrench",
    "use": "operate",
}

#: Words kept as they are: articles, pronouns, prepositions and particles.
FUNCTION_WORDS = frozenset(
    {"a", "an", "and", "another", "by", "in", "into", "it", "of", "off", "on", "onto", "out", "s", "so", "the"}
    | {"up", "without", "your"}
)


def words(text: str) -> list[str]:
    """Lower-cased words of ``text`` (punctuation and apostrophes split off)."""
    return re.findall(r"[a-z]+", text.lower())


@functools.cache
def training_words() -> frozenset[str]:
    """Every word of the 34 tasks' training instructions."""
    out: set[str] = set()
    for task in nlgoals_rs.tabletop_tasks():
        for text in nlgoals_rs.tabletop_instructions(task)[0]:
            out.update(words(text))
    return frozenset(out)


def substitute(text: str) -> str:
    """``text`` with every word of ``SYNONYMS`` replaced, case and punctuation kept as they are."""
    return re.sub(r"[A-Za-z]+", lambda m: SYNONYMS.get(m.group(0).lower(), m.group(0)), text)


def held_out_instruction(task: str) -> str:
    """The task's held-out instruction (what the thesis' evaluation conditions on)."""
    return nlgoals_rs.tabletop_instructions(task)[1]


def unseen_instruction(task: str) -> str:
    """The task's held-out instruction in words no training instruction contains (see ``SYNONYMS``)."""
    return substitute(held_out_instruction(task))


#: The evaluation's instruction sets: name -> task -> instruction.
PHRASINGS = {"held_out": held_out_instruction, "unseen": unseen_instruction}


def instruction_for(phrasing: str):
    """The task -> instruction function of ``phrasing`` ("held_out" or "unseen")."""
    if phrasing not in PHRASINGS:
        raise ValueError(f"phrasing must be one of {sorted(PHRASINGS)}, got {phrasing!r}")
    return PHRASINGS[phrasing]
