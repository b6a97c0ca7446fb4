"""The held-out-word protocol: the declared word splits, the rewording engine, and the text bank
that paraphrase augmentation draws from."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch

import nlgoals_rs
from nlgoals.augment import TextBank, check_probability
from nlgoals.eval.phrasings import (
    HELD_OUT_PARTS,
    babyai_rewording,
    held_out_instruction,
    instruction_for,
    rewording_touches,
    tabletop_phrasing_touches,
)
from nlgoals.features import Features, instruction_table
from nlgoals.rewording import PARTS, WordSplit, held_out, load_split, variants, words

#: Missions of the BabyAI levels the GMG experiment trains on (play and BabyAISmall).
PLAY_LEVELS = (
    "Custom-GoToObjK-v0",
    "Custom-GoToColorB-v0",
    "Custom-GoToObj-v0",
    "Custom-GoToColor-v0",
    "BabyAI-GoToLocal-v0",
    "BabyAI-PickupLoc-v0",
    "BabyAI-PutNextLocal-v0",
)


def babyai_missions(n: int = 40) -> list[str]:
    out = []
    for level in PLAY_LEVELS:
        env = nlgoals_rs.make(level)
        for seed in range(n):
            env.reset(seed=seed)
            out.append(env.mission)
    return out


def tabletop_training_words() -> set[str]:
    out: set[str] = set()
    for task in nlgoals_rs.tabletop_tasks():
        for text in nlgoals_rs.tabletop_instructions(task)[0]:
            out.update(words(text))
    return out


@pytest.mark.parametrize("world", ["babyai", "tabletop"])
def test_held_out_words_are_never_seen_in_training(world):
    split = load_split(world)
    seen = set(split.words("train"))
    seen |= tabletop_training_words() if world == "tabletop" else {w for m in babyai_missions() for w in words(m)}
    # Every held-out substitute and frame brings a word that no training instruction and no
    # training-side substitute contains (the engine's own check, with the world's instructions).
    split.check_disjoint(world, frozenset(seen))
    for table in split.parts.values():
        for expr, sides in table.items():
            for sub in sides["held_out"]:
                assert set(words(sub)) - seen, (expr, sub)


def test_babyai_split_covers_table_4_8_and_the_missions():
    split = load_split("babyai")
    table_4_8 = {
        "go to": ["move to", "navigate to", "proceed to", "advance to", "make your way to", "head to"],
        "red": ["scarlet", "crimson", "ruby", "carmine", "vermilion"],
        "ball": ["sphere", "orb", "globe", "circle", "marble"],
        "box": ["cube", "cuboid", "chest", "crate", "square", "rectangle"],
    }
    for expr, subs in table_4_8.items():
        part = next(p for p, t in split.parts.items() if expr in t)
        both = set(split.parts[part][expr]["train"]) | set(split.parts[part][expr]["held_out"])
        assert set(subs) <= both, expr
    # Every GoTo mission of the play data has its object word, and colours where it names one.
    for mission in babyai_missions(10):
        if mission.startswith("go to"):
            assert split.touches(mission, "object") and split.touches(mission, "verb"), mission


def test_held_out_rewording_changes_every_part_it_names_and_only_that():
    split = load_split("babyai")
    mission = "go to the red ball"
    for seed in range(50):
        told = {p: held_out(split, mission, seed, p) for p in HELD_OUT_PARTS}
        assert told["object"].startswith("go to the red ") and not told["object"].endswith(" ball")
        assert told["colour"].startswith("go to the ") and told["colour"].endswith(" ball")
        assert " red " not in told["colour"]
        assert told["verb"].endswith(" the red ball") and not told["verb"].startswith("go to")
        assert "go to the red ball" in told["frame"] and told["frame"] != mission
        held = split.words("held_out")
        assert {w for w in words(told["all"])} & held
        assert not {"go", "red", "ball"} & set(words(told["all"]))
        # The same (mission, seed) is told the same words: a rollout's instruction is fixed.
        assert held_out(split, mission, seed, "all") == told["all"]
    assert len({held_out(split, mission, s, "all") for s in range(200)}) > 50


def test_training_side_rewordings_use_training_words_only():
    split = load_split("babyai")
    train = split.words("train")
    rows = [variants(split, m, 16, 0) for m in ("go to the purple key", "pick up a grey box", "go to the object")]
    for row in rows:
        assert len(row) == 16
        for text in row[1:]:
            assert set(words(text)) <= train | {"a", "the"} | set(words(row[0])), text
    assert len(set(rows[0])) > 8
    assert variants(split, "go to the purple key", 16, 0) == rows[0]
    assert variants(split, "go to the purple key", 16, 1) != rows[0]


def test_longest_expression_wins_and_case_and_punctuation_stay():
    split = load_split("tabletop")
    rng = np.random.default_rng(0)
    text = split.reword("The red block on the table: pick it up", rng, "held_out", ("verb",))
    assert text.startswith("The red block on the table: ") and text.endswith(" it up")
    assert "pick" not in text
    told = split.reword("take the drawer's handle and pull it out", rng, "held_out", ("object",))
    assert re.fullmatch(r"take the \w+'s \w+ and pull it out", told) and "drawer" not in told
    # "sliding door" is one expression, matched before "door".
    told = split.reword("grab the handle of the sliding door", rng, "held_out", ("object",))
    assert "sliding" not in told and "door" not in told


@pytest.mark.parametrize(
    "patch, message",
    [
        (lambda d: d.pop("frames"), "missing field 'frames'"),
        (lambda d: d["parts"].update(size={}), "unknown part"),
        (lambda d: d["parts"]["verb"]["go to"].pop("held_out"), "needs exactly the sides"),
        (lambda d: d["parts"]["verb"]["go to"].update(held_out=[]), "held_out is empty"),
        (lambda d: d["parts"]["verb"]["go to"].update(held_out=["move to"]), "on both sides"),
        (
            lambda d: d["parts"]["colour"]["red"].update(held_out=["ruby scarlet"]),
            "every word of 'ruby scarlet' is seen",
        ),
        (lambda d: d["frames"].update(held_out=["please {s} now"]), "is seen in training"),
        (lambda d: d["frames"].update(train=["go {s} {s}"]), "exactly once"),
    ],
)
def test_a_bad_split_is_refused_with_the_field_named(patch, message):
    data = json.loads(open_split_text("babyai"))
    patch(data)
    with pytest.raises(ValueError, match=re.escape(message)):
        WordSplit.from_json(json.dumps(data), "mine.json")


def open_split_text(world: str) -> str:
    from importlib import resources

    return resources.files("nlgoals").joinpath("configs", "words", f"{world}.json").read_text()


def test_the_record_names_the_file_it_came_from():
    import hashlib

    for world in ("babyai", "tabletop"):
        rec = load_split(world).record()
        assert rec["sha256"] == hashlib.sha256(open_split_text(world).encode()).hexdigest()
        assert rec["world"] == world and set(rec["parts"]) <= set(PARTS)
        json.dumps(rec)  # goes into results.json as it is


def test_gmg_rewordings_by_name():
    mission = "go to the green object"
    assert babyai_rewording("textual") is None and babyai_rewording("visual") is None
    assert babyai_rewording("paraphrased") is nlgoals_rs.paraphrase_mission
    told = babyai_rewording("held_out:colour")(mission, 7)
    assert told.startswith("go to the ") and told.endswith(" object") and "green" not in told
    assert babyai_rewording("train_words")(mission, 7) == babyai_rewording("train_words")(mission, 7)
    assert not rewording_touches("held_out:colour", "go to the key")
    assert rewording_touches("held_out:all", "go to the key")
    with pytest.raises(ValueError, match="part must be one of"):
        babyai_rewording("held_out:adverb")


def test_tabletop_held_out_word_phrasings():
    for task in nlgoals_rs.tabletop_tasks():
        base = held_out_instruction(task)
        for part in HELD_OUT_PARTS:
            f = instruction_for(f"held_out_words:{part}")
            told = f(task, 3)
            assert told == f(task, 3)
            if tabletop_phrasing_touches(f"held_out_words:{part}", task):
                assert told != base, (task, part)
            else:
                assert part == "colour" and told == base
    colour = [t for t in nlgoals_rs.tabletop_tasks() if tabletop_phrasing_touches("held_out_words:colour", t)]
    assert 20 <= len(colour) < 34  # the block tasks and the green LED, not the drawer or the bulb


class CountingBackbone:
    """Text features that record what was encoded: a stand-in for a frozen backbone."""

    emb_dim = 4

    def __init__(self):
        self.seen: list[str] = []

    def encode_text(self, texts):
        self.seen += list(texts)
        return torch.tensor([[len(t), t.count(" "), hash(t) % 97, 1.0] for t in texts], dtype=torch.float32)

    def reference(self):
        return {"kind": "counting"}


def test_text_bank_draws_originals_and_rewordings_at_the_switch_probability(tmp_path):
    texts = ["go to the red ball", "go to the key", "go to the red ball", "go to the blue box"]
    distinct, text_id = instruction_table(texts)
    assert list(distinct) == sorted(set(texts)) and [distinct[i] for i in text_id] == texts
    backbone = CountingBackbone()
    bank = TextBank.of_rows(backbone, texts, "babyai", tmp_path)
    assert bank.features.shape == (3, 16, 4)
    assert len(backbone.seen) == 48 and not set(words(" ".join(backbone.seen))) & load_split("babyai").words(
        "held_out"
    ) - load_split("babyai").words("train")
    original = backbone.encode_text(texts)
    rng = np.random.default_rng(0)
    assert torch.equal(bank.draw(np.arange(4), 0.0, rng), original)
    drawn = torch.stack([bank.draw(np.arange(4), 1.0, rng) for _ in range(50)])
    assert (drawn != original).any(dim=-1).float().mean() > 0.8  # rewordings, mostly different strings
    # A second build reads the cache instead of encoding again.
    again = CountingBackbone()
    assert torch.equal(TextBank.of_rows(again, texts, "babyai", tmp_path).features, bank.features)
    assert again.seen == []
    with pytest.raises(ValueError, match="store their instructions"):
        TextBank.of_features(
            backbone,
            Features({"start": 0, "end": 0, "text": 0, "task": 0, "split": 0, "frame_size": 64, "digest": "x"}),
            "babyai",
        )
    with pytest.raises(ValueError, match=r"clipt.augment must be a probability"):
        check_probability("clipt.augment", 1.5)


def test_word_knowledge_scores_a_text_side_that_knows_the_words_and_one_that_does_not():
    from nlgoals.eval.phrasings import word_knowledge, word_knowledge_table

    split = load_split("babyai")
    owner = {}
    for table in split.parts.values():
        for i, (expr, sides) in enumerate(table.items()):
            for phrase in (expr, *sides["train"], *sides["held_out"]):
                owner[phrase] = i

    def knowing(texts):  # every phrase at its expression's one-hot
        return torch.nn.functional.one_hot(torch.tensor([owner[t] for t in texts]), 8).float()

    def blind(texts):  # every phrase at the same point: the first expression always nearest
        return torch.ones(len(texts), 8)

    good, bad = word_knowledge(knowing, "babyai"), word_knowledge(blind, "babyai")
    for part, table in split.parts.items():
        assert good[part]["held_out"]["share"] == 1.0 and good[part]["train"]["share"] == 1.0
        first = len(next(iter(table.values()))["held_out"])
        assert bad[part]["held_out"]["hits"] == first and good[part]["chance"] == 1 / len(table)
    assert "| colour | 1.00 (" in word_knowledge_table(good)


def test_ambiguous_colours_are_on_neither_side_and_replace_only_their_colour():
    split = load_split("babyai")
    assert split.ambiguous == {
        "red": ("maroon", "rose", "magenta"),
        "blue": ("aquamarine", "turquoise", "indigo"),
    }
    assert split.recolour("go to the red object", "maroon") == "go to the maroon object"
    assert (
        split.recolour("put the red ball next to the blue key", "indigo") == "put the red ball next to the indigo key"
    )
    assert not split.ambiguous_touches("go to the green object", "rose")
    assert babyai_rewording("colour_word:turquoise")("go to the blue object", 0) == "go to the turquoise object"
    assert rewording_touches("colour_word:turquoise", "go to the blue object")
    with pytest.raises(ValueError, match="not an ambiguous colour"):
        babyai_rewording("colour_word:red")
    data = json.loads(open_split_text("babyai"))
    data["ambiguous_colours"]["red"].append("crimson")  # a training-side substitute
    with pytest.raises(ValueError, match=r"ambiguous_colours.red: \['crimson'\] are on a side"):
        WordSplit.from_json(json.dumps(data), "mine.json")
    data["ambiguous_colours"] = {"orange": ["amber"]}
    with pytest.raises(ValueError, match="not a colour expression"):
        WordSplit.from_json(json.dumps(data), "mine.json")
