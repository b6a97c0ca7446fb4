"""The thesis levels and the declarative confound: statistics over many seeds, and errors."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import nlgoals_rs
from nlgoals_rs import COLOR_TO_IDX, OBJECT_TO_IDX

KEY, BALL, BOX = OBJECT_TO_IDX["key"], OBJECT_TO_IDX["ball"], OBJECT_TO_IDX["box"]
RED = COLOR_TO_IDX["red"]
SMALL = ["Custom-GoToObjK-v0", "Custom-GoToObjBx-v0", "Custom-GoToObjBl-v0",
         "Custom-GoToColorR-v0", "Custom-GoToColorG-v0", "Custom-GoToColorB-v0"]  # fmt: skip
CONFOUND = [("key", "red")]


def objects(env):
    """(type, colour) of every key, ball and box on the grid."""
    enc = env.grid_encoding().reshape(-1, 3)
    return [(int(t), int(c)) for t, c, _ in enc if t in (KEY, BALL, BOX)]


COLOR_OBJ = [f"Custom-GoTo{c}{t}-v0" for c in ("Red", "Green", "Blue") for t in ("Ball", "Box", "Key")]
REGIONS = [f"Custom-GoTo{kind}{q}-v0" for kind in ("Region", "Corner") for q in ("TL", "TR", "BL", "BR")]


def test_thesis_levels_have_the_thesis_parameters():
    assert nlgoals_rs.level_ids("thesis") == [*SMALL, *COLOR_OBJ, *REGIONS, "Custom-GoToObj-v0", "Custom-GoToColor-v0"]
    for lid, mission in zip(SMALL, ["go to the key", "go to the box", "go to the ball", "go to the red object",
                                    "go to the green object", "go to the blue object"], strict=True):  # fmt: skip
        env = nlgoals_rs.make(lid, seed=0)
        assert (env.width, env.height, env.max_steps) == (8, 8, 64)
        for seed in range(200):
            env.reset(seed=seed)
            assert env.mission == mission
            objs = objects(env)
            assert len(objs) == 4  # the goal and 3 distractors
            assert {c for _, c in objs} <= {COLOR_TO_IDX[c] for c in ("red", "green", "blue")}
            goal_t = {"key": KEY, "box": BOX, "ball": BALL}.get(mission.split()[-1])
            if goal_t is not None:  # only one object of the goal's type
                assert sum(t == goal_t for t, _ in objs) == 1
            else:  # only one object of the goal's colour
                assert sum(c == COLOR_TO_IDX[mission.split()[3]] for _, c in objs) == 1


@pytest.mark.parametrize("level_id", [*SMALL, "Custom-GoToObj-v0", "Custom-GoToColor-v0", "BabyAI-GoToLocal-v0"])
def test_confound_keys_are_red_and_red_objects_are_keys(level_id):
    env = nlgoals_rs.make(level_id, seed=0, confound=CONFOUND)
    seeds = 10_000 if level_id == "Custom-GoToObjK-v0" else 2_000
    for seed in range(seeds):
        env.reset(seed=seed)
        for t, c in objects(env):
            assert (t == KEY) == (c == RED), f"{level_id} seed {seed}: {objects(env)}"


def red_histogram(env, seeds=range(10_000), digest=None):
    """Scenes of ``Custom-GoToObjK-v0`` by number of red non-keys (1, 2, 3), checking that the key is
    never red and some non-key always is; ``digest`` is fed every scene."""
    red_counts = np.zeros(4, int)
    for seed in seeds:
        env.reset(seed=seed)
        objs = objects(env)
        keys = [c for t, c in objs if t == KEY]
        assert len(keys) == 1 and keys[0] != RED, f"seed {seed}: {objs}"
        reds = sum(c == RED and t != KEY for t, c in objs)
        assert reds >= 1, f"seed {seed}: {objs}"
        red_counts[reds] += 1
        if digest is not None:
            digest.update(scene_bytes(env))
    return red_counts


def scene_bytes(env):
    return env.grid_encoding().tobytes() + bytes([*env.agent_pos, env.agent_dir]) + env.mission.encode()


def assert_distribution(counts, probs):
    """Every bin within 4.5 standard errors of its probability (a false alarm ~1e-5 per bin)."""
    n = counts.sum()
    probs = np.asarray(probs, float)
    se = np.sqrt(probs * (1 - probs) / n)
    assert (np.abs(counts / n - probs) <= 4.5 * se).all(), (counts.tolist(), (probs * n).round(1).tolist())


#: The reference's recolouring (3 distractors, each red with probability 1/3; none red -> one
#: recoloured): 1/2/3 red objects with probabilities 20/27, 6/27, 1/27.
RECOLOUR_PROBS = [0, 20 / 27, 6 / 27, 1 / 27]
#: Rejection keeps the scenes with at least one red distractor: 12/19, 6/19, 1/19.
REJECT_PROBS = [0, 12 / 19, 6 / 19, 1 / 19]


def test_decorrelate_recolours_like_the_reference_by_default():
    env = nlgoals_rs.make("Custom-GoToObjK-v0", seed=0, confound=CONFOUND, decorrelate=True)
    counts = red_histogram(env)
    print("recolour 1/2/3 red:", counts[1:].tolist())
    assert_distribution(counts, RECOLOUR_PROBS)
    explicit = nlgoals_rs.make(
        "Custom-GoToObjK-v0", seed=0, confound=CONFOUND, decorrelate=True, decorrelation="recolour"
    )
    for seed in range(200):
        env.reset(seed=seed)
        explicit.reset(seed=seed)
        assert scene_bytes(env) == scene_bytes(explicit)


#: SHA-256 of every scene of seeds 0..9999 (`scene_bytes`), recorded before decorrelation had
#: procedures (commit 71f0d3b): rejection must keep generating exactly these.
REJECT_DIGEST = "2af5333aba9b6c76"
REJECT_FIRST_SEEDS = [
    "dd5da609bc406876",
    "111a064b406b9a92",
    "ded4c8b0f6ad651c",
    "d3d1fa094ba16a89",
    "14d0ec199888d9d1",
]


def test_decorrelate_by_rejection_is_unchanged():
    env = nlgoals_rs.make("Custom-GoToObjK-v0", seed=0, confound=CONFOUND, decorrelate=True, decorrelation="reject")
    for seed, want in enumerate(REJECT_FIRST_SEEDS):
        env.reset(seed=seed)
        assert hashlib.sha256(scene_bytes(env)).hexdigest()[:16] == want, f"seed {seed}"
    digest = hashlib.sha256()
    counts = red_histogram(env, digest=digest)
    print("reject 1/2/3 red:", counts[1:].tolist())
    assert digest.hexdigest()[:16] == REJECT_DIGEST
    assert counts.tolist() == [0, 6301, 3169, 530]  # as recorded before the change
    assert_distribution(counts, REJECT_PROBS)


@pytest.mark.parametrize("decorrelation", ["recolour", "reject"])
def test_the_inversion_go_to_red_never_a_red_key_and_always_a_non_red_key(decorrelation):
    env = nlgoals_rs.make(
        "Custom-GoToColorR-v0", seed=0, confound=CONFOUND, decorrelate=True, decorrelation=decorrelation
    )
    key_counts = np.zeros(4, int)
    for seed in range(10_000):
        env.reset(seed=seed)
        objs = objects(env)
        reds = [t for t, c in objs if c == RED]
        assert len(reds) == 1 and reds[0] != KEY, f"seed {seed}: {objs}"
        keys = sum(t == KEY for t, c in objs)  # none of them red
        assert keys >= 1, f"seed {seed}: {objs}"
        key_counts[keys] += 1
    assert_distribution(key_counts, RECOLOUR_PROBS if decorrelation == "recolour" else REJECT_PROBS)


GREEN = COLOR_TO_IDX["green"]
BALL_GREEN = [("ball", "green")]


def test_another_pair_confounded_every_ball_green_and_every_green_object_a_ball():
    env = nlgoals_rs.make("Custom-GoToObjBl-v0", seed=0, confound=BALL_GREEN)
    for seed in range(2_000):
        env.reset(seed=seed)
        for t, c in objects(env):
            assert (t == BALL) == (c == GREEN), f"seed {seed}: {objects(env)}"


@pytest.mark.parametrize("decorrelation", ["recolour", "reject"])
def test_another_pair_decorrelated_in_both_directions(decorrelation):
    kw = {"confound": BALL_GREEN, "decorrelate": True, "decorrelation": decorrelation}
    by_type = nlgoals_rs.make("Custom-GoToObjBl-v0", seed=0, **kw)  # "go to the ball"
    by_colour = nlgoals_rs.make("Custom-GoToColorG-v0", seed=0, **kw)  # "go to the green object"
    for seed in range(2_000):
        by_type.reset(seed=seed)
        objs = objects(by_type)
        assert (BALL, GREEN) not in objs, f"seed {seed}: {objs}"
        assert any(c == GREEN and t != BALL for t, c in objs), f"seed {seed}: {objs}"
        by_colour.reset(seed=seed)
        objs = objects(by_colour)
        assert (BALL, GREEN) not in objs, f"seed {seed}: {objs}"
        assert any(t == BALL and c != GREEN for t, c in objs), f"seed {seed}: {objs}"


def test_decorrelation_reaches_vec_env_solve_seeds_and_gymnasium():
    kw = {"confound": CONFOUND, "decorrelate": True}
    n, differ = 16, 0
    for decorrelation in ("recolour", "reject"):
        vec = nlgoals_rs.VecEnv("Custom-GoToObjK-v0", n, seed=100, decorrelation=decorrelation, **kw)
        obs, _ = vec.reset(seed=100)
        for i in range(n):
            one = nlgoals_rs.make("Custom-GoToObjK-v0", seed=100 + i, decorrelation=decorrelation, **kw)
            np.testing.assert_array_equal(obs["image"][i], one.reset(seed=100 + i)[0]["image"])
            other = nlgoals_rs.make("Custom-GoToObjK-v0", seed=100 + i, decorrelation="reject", **kw)
            differ += decorrelation == "recolour" and scene_bytes(one) != scene_bytes(other)
        seeds = list(range(100, 100 + n))
        _, lengths, _, _ = nlgoals_rs.solve_seeds("Custom-GoToObjK-v0", seeds, decorrelation=decorrelation, **kw)
        for i, seed in enumerate(seeds):
            one = nlgoals_rs.make("Custom-GoToObjK-v0", seed=seed, decorrelation=decorrelation, **kw)
            assert len(one.solve()["actions"]) == lengths[i]
    assert differ > 0
    gym_env = pytest.importorskip("nlgoals_rs.gymnasium_env")
    env = gym_env.BabyAIEnv("Custom-GoToObjK-v0", decorrelation="reject", **kw)
    env.reset(seed=3)
    ref = nlgoals_rs.make("Custom-GoToObjK-v0", seed=3, decorrelation="reject", **kw)
    assert scene_bytes(env.native) == scene_bytes(ref)


def test_confounded_levels_are_deterministic_per_seed():
    a = nlgoals_rs.make("Custom-GoToObj-v0", seed=5, confound=CONFOUND)
    b = nlgoals_rs.make("Custom-GoToObj-v0", seed=5, confound=CONFOUND)
    for seed in range(100):
        a.reset(seed=seed)
        b.reset(seed=seed)
        np.testing.assert_array_equal(a.grid_encoding(), b.grid_encoding())
        assert (a.mission, a.agent_pos, a.agent_dir) == (b.mission, b.agent_pos, b.agent_dir)


def test_an_empty_confound_changes_nothing():
    a = nlgoals_rs.make("BabyAI-GoToLocal-v0", seed=0)
    b = nlgoals_rs.make("BabyAI-GoToLocal-v0", seed=0, confound=[])
    for seed in range(50):
        a.reset(seed=seed)
        b.reset(seed=seed)
        np.testing.assert_array_equal(a.grid_encoding(), b.grid_encoding())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"confound": [("kye", "red")]}, r"confound: pair 0: unknown object type or region \"kye\""),
        ({"confound": [("key", "rouge")]}, 'unknown colour or region "rouge"'),
        ({"confound": [("key", "ball")]}, "names two types"),
        ({"confound": [("key", "red"), ("ball", "red")]}, "repeats"),
        ({"confound": [("wall", "red")]}, "wall"),
        ({"decorrelate": True}, "needs confound pairs"),
        ({"confound": CONFOUND, "decorrelate": True, "decorrelation": "recolor"}, "decorrelation must be"),
    ],
)
def test_bad_confounds_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        nlgoals_rs.make("Custom-GoToObjK-v0", seed=0, **kwargs)
    with pytest.raises(ValueError, match=message):
        nlgoals_rs.VecEnv("Custom-GoToObjK-v0", 1, **kwargs)
    with pytest.raises(ValueError, match=message):
        nlgoals_rs.solve_seeds("Custom-GoToObjK-v0", [0], **kwargs)


@pytest.mark.parametrize("decorrelation", ["recolour", "reject"])
def test_an_unsatisfiable_confound_errors_instead_of_hanging(decorrelation):
    # The only object is a red ball, so there is never a green non-ball object to keep.
    with pytest.raises(ValueError, match="generation failed"):
        nlgoals_rs.make(
            "BabyAI-GoToRedBallNoDists-v0",
            seed=0,
            confound=[("ball", "green")],
            decorrelate=True,
            decorrelation=decorrelation,
        )
    # "go to the red object" needs a non-red door, which no distractor can become.
    with pytest.raises(ValueError, match="generation failed"):
        nlgoals_rs.make("Custom-GoToColorR-v0", seed=0, confound=[("door", "red")], decorrelate=True)


def test_the_native_confound_is_the_one_parser_and_answers_the_scorers_questions():
    c = nlgoals_rs.Confound("key:red, green:ball")
    assert c.pairs == [("key", "red"), ("ball", "green")] and not c.has_positions
    assert str(c) == "key:red,ball:green" and repr(c) == "Confound('key:red,ball:green')"
    assert nlgoals_rs.Confound(c.pairs) == c and nlgoals_rs.Confound([("red", "key"), ("ball", "green")]) == c
    assert str(nlgoals_rs.Confound("none")) == "none" and nlgoals_rs.Confound([]).pairs == []
    for bad, message in [
        ("key", "is not type:colour"),
        ("kye:red", 'pair 0: unknown object type or region "kye"'),
        ("key:red,box:red", "repeats"),
        ("red:blue", "names two colours"),
        ("key:red,red ball:bottom-right", "no red ball exists"),
    ]:
        with pytest.raises(ValueError, match=message):
            nlgoals_rs.Confound(bad)
    with pytest.raises(ValueError, match="a list of"):
        nlgoals_rs.Confound(3)
    assert c.sides() == [([("type", "key")], [("colour", "red")]), ([("type", "ball")], [("colour", "green")])]
    assert c.confounding(("type", "key")) == [[("colour", "red")], [("type", "ball")], [("colour", "green")]]
    assert c.confounding([("colour", "green")]) == [[("type", "key")], [("colour", "red")], [("type", "ball")]]
    with pytest.raises(ValueError, match='goal: unknown type "kye"'):
        c.confounding(("type", "kye"))
    t, k = nlgoals_rs.OBJECT_TO_IDX, nlgoals_rs.COLOR_TO_IDX
    cells = np.array(
        [[t["box"], k["red"], 0], [t["key"], k["blue"], 0], [t["door"], k["red"], 0], [t["empty"], 0, 0]], np.uint8
    )
    at = np.array([[1, 1], [2, 2], [3, 3], [4, 4]], np.int64)
    key = nlgoals_rs.GoalJudge("Custom-GoToObjK-v0", c)
    red = nlgoals_rs.GoalJudge("Custom-GoToColorR-v0", c)
    assert key.goal == [("type", "key")] and red.goal == [("colour", "red")]
    assert key.confound_at(cells, at).tolist() == [True, False, False, False]
    assert key.goal_at(cells, at).tolist() == [False, True, False, False]
    assert red.confound_at(cells, at).tolist() == [False, True, False, False]
    with pytest.raises(ValueError, match="not \\(N, 3\\)"):
        key.confound_at(np.zeros((2, 2), np.uint8), at[:2])
    with pytest.raises(ValueError, match="positions: shape"):
        key.goal_at(cells, at[:2])
    with pytest.raises(ValueError, match="names no fixed goal"):
        nlgoals_rs.GoalJudge("BabyAI-GoToLocal-v0", c)
    assert c.twins(("type", "key"), ("colour", "red")) and not c.twins(("type", "key"), ("colour", "green"))


def test_what_each_level_names_is_what_its_missions_say():
    """``level_goal`` comes from the level registry; each fixed goal appears in every mission, and
    ``level_naming`` finds the level back."""
    named = {lv: nlgoals_rs.level_goal(lv) for lv in nlgoals_rs.level_ids()}
    fixed = {lv: g for lv, g in named.items() if g is not None}
    assert {lv: g for lv, g in fixed.items() if lv in SMALL} == {
        "Custom-GoToObjK-v0": [("type", "key")],
        "Custom-GoToObjBx-v0": [("type", "box")],
        "Custom-GoToObjBl-v0": [("type", "ball")],
        "Custom-GoToColorR-v0": [("colour", "red")],
        "Custom-GoToColorG-v0": [("colour", "green")],
        "Custom-GoToColorB-v0": [("colour", "blue")],
    }
    assert sorted(fixed) == sorted([*SMALL, *COLOR_OBJ, *REGIONS])
    assert fixed["Custom-GoToRedBall-v0"] == [("type", "ball"), ("colour", "red")]
    assert fixed["Custom-GoToCornerBR-v0"] == [("position", "bottom-right-corner")]
    phrase = {
        "top-left": "top left",
        "top-right": "top right",
        "bottom-left": "bottom left",
        "bottom-right": "bottom right",
    }
    for level, goal in fixed.items():
        assert nlgoals_rs.level_naming(goal) == level
        for seed in range(5):
            mission = nlgoals_rs.make(level, seed=seed).mission
            for attribute, value in goal:
                if attribute == "position":
                    corner = value.endswith("-corner")
                    words = phrase[value.removesuffix("-corner")] + (" corner" if corner else "")
                    assert mission == f"go to the object in the {words}", mission
                else:
                    assert value in mission.split()
    assert nlgoals_rs.level_naming(("colour", "purple")) is None
    with pytest.raises(ValueError, match="unknown level id"):
        nlgoals_rs.level_goal("BabyAI-Nope-v0")
