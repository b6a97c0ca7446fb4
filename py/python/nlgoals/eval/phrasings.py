"""Instructions in words training never used: the unseen-phrasing evaluation (after thesis §4.3.2,
Table 4.8, whose synonym substitutions probe whether a policy follows the meaning of an
instruction or its surface form).

Tabletop: each task's held-out instruction with every content word replaced by a synonym that
occurs in none of the 34 tasks' training instructions (function words such as "the", "it", "into"
stay). A text side trained on our instructions alone maps these words to ``<unk>`` or to
embeddings training never moved; a pre-trained sentence encoder knows them.

BabyAI: the thesis' own substitutions (``gen-dataset --paraphrase``; verbs, colours, objects),
applied to evaluation missions by ``nlgoals_rs.paraphrase_mission``.

Both worlds: the held-out side of the declared word split (``nlgoals.rewording``,
``configs/words/<world>.json``), one part of the instruction at a time (object word, colour word,
verb, sentence frame) or all of them, seeded per rollout. No training stage sees these words, not
even with paraphrase augmentation on.
"""

from __future__ import annotations

import functools
import re

import nlgoals_rs
from nlgoals.rewording import PARTS, held_out, load_split, text_seed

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


def held_out_instruction(task: str, row: int = 0) -> str:
    """The task's held-out instruction (what the thesis' evaluation conditions on); ``row``, the
    rollout, does not change it."""
    return nlgoals_rs.tabletop_instructions(task)[1]


def unseen_instruction(task: str, row: int = 0) -> str:
    """The task's held-out instruction in words no training instruction contains (see ``SYNONYMS``)."""
    return substitute(held_out_instruction(task))


#: The held-out-word rows: every part reworded at once, then each part alone.
HELD_OUT_PARTS = ("all", *PARTS)


def held_out_words(part: str):
    """task, rollout -> the task's held-out instruction with ``part`` (or "all") in the split's
    held-out words, drawn per rollout."""
    if part not in HELD_OUT_PARTS:
        raise ValueError(f"part must be one of {HELD_OUT_PARTS}, got {part!r}")

    def instruction(task: str, row: int = 0) -> str:
        return held_out(load_split("tabletop"), held_out_instruction(task), row, part)

    return instruction


#: The evaluation's instruction sets: name -> (task, rollout) -> instruction.
PHRASINGS = {
    "held_out": held_out_instruction,
    "unseen": unseen_instruction,
    **{f"held_out_words:{p}": held_out_words(p) for p in HELD_OUT_PARTS},
}


def instruction_for(phrasing: str):
    """The (task, rollout) -> instruction function of ``phrasing`` (a name of ``PHRASINGS``)."""
    if phrasing not in PHRASINGS:
        raise ValueError(f"phrasing must be one of {sorted(PHRASINGS)}, got {phrasing!r}")
    return PHRASINGS[phrasing]


def tabletop_phrasing_touches(phrasing: str, task: str) -> bool:
    """Whether ``phrasing`` rewords anything of ``task``'s held-out instruction (a colour row
    leaves an instruction without a colour word as it is)."""
    if not phrasing.startswith("held_out_words:"):
        return True
    part = phrasing.split(":", 1)[1]
    return part == "all" or load_split("tabletop").touches(held_out_instruction(task), part)


# --- BabyAI missions ------------------------------------------------------------------------------


def _train_words(mission: str, seed: int) -> str:
    import numpy as np

    return load_split("babyai").reword(mission, np.random.default_rng([seed, text_seed(mission)]), "train")


def babyai_rewording(name: str):
    """(mission, env seed) -> what the rollout is told, for the GMG evaluation's rewordings:
    "paraphrased" (thesis Table 4.8's substitutions), "train_words" (the split's training side, what
    paraphrase augmentation shows), "held_out:PART" (PART of ``HELD_OUT_PARTS`` in held-out words),
    "colour_word:NAME" (the colour told as the ambiguous colour NAME of the split).
    None for a name that is no rewording (a goal modality)."""
    if name == "paraphrased":
        return nlgoals_rs.paraphrase_mission
    if name == "train_words":
        return _train_words
    if name.startswith("held_out:"):
        part = name.split(":", 1)[1]
        if part not in HELD_OUT_PARTS:
            raise ValueError(f"rewording {name!r}: the part must be one of {HELD_OUT_PARTS}")
        return lambda mission, seed: held_out(load_split("babyai"), mission, seed, part)
    if name.startswith("colour_word:"):
        word = name.split(":", 1)[1]
        load_split("babyai").recolour("", word)  # an unknown name fails here, not mid-evaluation
        return lambda mission, seed: load_split("babyai").recolour(mission, word)
    return None


def rewording_touches(name: str, mission: str) -> bool:
    """Whether rewording ``name`` can change ``mission`` (a colour row skips missions without one;
    an ambiguous colour, missions without the colour it is filed under)."""
    if name.startswith("colour_word:"):
        return load_split("babyai").ambiguous_touches(mission, name.split(":", 1)[1])
    if not name.startswith("held_out:"):
        return True
    part = name.split(":", 1)[1]
    return part == "all" or load_split("babyai").touches(mission, part)


# --- what a text side knows of the split's words ---------------------------------------------------


def word_knowledge(encode_text, world: str) -> dict:
    """Does a text side place each substitute nearest its own expression? Per part of ``world``'s
    split and per side, the share of substitutes whose nearest expression of that part (cosine of
    ``encode_text``'s features of the bare phrases) is the one it substitutes, with the count and
    the chance rate (one over the part's expressions). A side that knows the held-out words as
    well as the training ones can carry what training taught to words it never trained on; one
    at chance cannot, whatever the policy learned."""
    import torch

    split = load_split(world)
    out: dict = {}
    for part, table in split.parts.items():
        exprs = list(table)
        with torch.no_grad():
            anchors = torch.nn.functional.normalize(encode_text(exprs).float(), dim=-1)
        out[part] = {"chance": 1 / len(exprs)}
        for side in ("train", "held_out"):
            rows = [(i, s) for i, e in enumerate(exprs) for s in table[e][side]]
            if not rows:
                continue
            with torch.no_grad():
                subs = torch.nn.functional.normalize(encode_text([s for _, s in rows]).float(), dim=-1)
            nearest = (subs @ anchors.T).argmax(dim=1).tolist()
            hits = sum(int(n == i) for n, (i, _) in zip(nearest, rows, strict=True))
            out[part][side] = {"hits": hits, "n": len(rows), "share": hits / len(rows)}
    return out


def word_knowledge_table(knowledge: dict) -> str:
    """Markdown of ``word_knowledge``."""
    lines = [
        "| part | training substitutes nearest their expression | held-out substitutes | chance |",
        "|---|---|---|---|",
    ]
    for part, k in knowledge.items():
        cells = [f"{k[s]['share']:.2f} ({k[s]['hits']}/{k[s]['n']})" if s in k else "—" for s in ("train", "held_out")]
        lines.append(f"| {part} | " + " | ".join(cells) + f" | {k['chance']:.2f} |")
    return "\n".join(lines) + "\n"
