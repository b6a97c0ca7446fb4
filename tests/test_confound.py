"""The thesis levels and the declarative confound: statistics over many seeds, and errors."""

from __future__ import annotations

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


def test_thesis_levels_have_the_thesis_parameters():
    assert nlgoals_rs.level_ids("thesis") == [*SMALL, "Custom-GoToObj-v0", "Custom-GoToColor-v0"]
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


def test_decorrelate_goal_key_never_red_and_a_red_distractor_always():
    env = nlgoals_rs.make("Custom-GoToObjK-v0", seed=0, confound=CONFOUND, decorrelate=True)
    red_counts = np.zeros(4, int)
    for seed in range(10_000):
        env.reset(seed=seed)
        objs = objects(env)
        keys = [c for t, c in objs if t == KEY]
        assert len(keys) == 1 and keys[0] != RED, f"seed {seed}: {objs}"
        reds = sum(c == RED and t != KEY for t, c in objs)
        assert reds >= 1, f"seed {seed}: {objs}"
        red_counts[reds] += 1
    # Not degenerate: several red distractors happen too.
    assert red_counts[2] > 0 and red_counts[1] > red_counts[3]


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
        ({"confound": [("kye", "red")]}, r"confound\[0\]: unknown object type \"kye\""),
        ({"confound": [("key", "rouge")]}, 'unknown colour "rouge"'),
        ({"confound": [("key", "red"), ("ball", "red")]}, "repeats"),
        ({"confound": [("wall", "red")]}, "wall"),
        ({"decorrelate": True}, "needs confound pairs"),
    ],
)
def test_bad_confounds_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        nlgoals_rs.make("Custom-GoToObjK-v0", seed=0, **kwargs)


def test_an_unsatisfiable_confound_errors_instead_of_hanging():
    # The only object is a red ball, so there is never a green non-ball object to keep.
    with pytest.raises(ValueError, match="generation failed"):
        nlgoals_rs.make("BabyAI-GoToRedBallNoDists-v0", seed=0, confound=[("ball", "green")], decorrelate=True)
