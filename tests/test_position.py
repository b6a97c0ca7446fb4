"""Position as a confoundable attribute: the gridworld puts a look in its region (and keeps it out
when decorrelated), and the GMG scorer judges a position goal by where the faced object lies.
The scorer is checked by scripted walks: an agent that walks to the region only scores the
confounding goal; one that walks to the intended object outside the region scores the intended."""

from __future__ import annotations

import numpy as np
import pytest

import nlgoals_rs
from nlgoals.eval.baselines import objects_of, shortest_plan
from nlgoals.eval.confound import Confound, level_goal
from nlgoals.eval.gmg import DONE, Actor, GMGEvalConfig, Scorer, protocol, run, summarize

T, C = nlgoals_rs.OBJECT_TO_IDX, nlgoals_rs.COLOR_TO_IDX
BR = [(x, y) for x in (4, 5, 6) for y in (4, 5, 6)]  # the bottom-right quadrant of the 8x8 room


class WalkTo(Actor):
    """Walks by a shortest path to face the first object ``pick(cell, encoding)`` accepts, then
    keeps still (an actor that knows the scene, to test the scorer)."""

    def __init__(self, config: GMGEvalConfig, seeds: list[int], pick):
        self.config, self.seeds, self.pick = config, seeds, pick
        self.plans: list[list[int]] = []

    def begin(self, vec, rows):
        self.plans = []
        for i in rows:
            env = nlgoals_rs.make(
                self.config.level,
                seed=int(self.seeds[i]),
                confound=list(Confound(self.config.confound).pairs),
                decorrelate=not self.config.confounded,
            )
            grid = env.grid_encoding()
            plans = [
                shortest_plan(grid, env.agent_pos, env.agent_dir, c) for c, enc in objects_of(grid) if self.pick(c, enc)
            ]
            reachable = [p for p in plans if p is not None]
            self.plans.append(min(reachable, key=len) if reachable else [])

    def act(self, vec, obs, t, active):
        return np.array([self.plans[i][t] if t < len(self.plans[i]) else DONE for i in active], np.int64)


def walk(level: str, confound: list, pick, confounded: bool = False, n: int = 60) -> dict:
    cfg = GMGEvalConfig(level=level, confound=tuple(confound), confounded=confounded, num_rollouts=n, max_steps=40)
    seeds = [cfg.start_seed + i for i in range(n)]
    return summarize(run(WalkTo(cfg, seeds, pick), cfg, seeds))


def test_a_look_lies_in_its_region_in_training_and_outside_it_when_decorrelated():
    for seed in range(300):
        env = nlgoals_rs.make("Custom-GoToObjK-v0", seed=seed, confound=[("ball", "bottom-right")])
        for (x, y), enc in objects_of(env.grid_encoding()):
            assert (enc[0] == T["ball"]) == ((x, y) in BR), f"seed {seed}"
        env = nlgoals_rs.make("Custom-GoToObjBl-v0", seed=seed, confound=[("ball", "bottom-right")], decorrelate=True)
        objs = objects_of(env.grid_encoding())
        assert not any(enc[0] == T["ball"] and c in BR for c, enc in objs)
        assert any(c in BR for c, _ in objs), f"seed {seed}: no witness in the region"
    # The thesis' own (§4.3.1): the red ball always in the bottom-right cell.
    for seed in range(100):
        env = nlgoals_rs.make("Custom-GoToRedBall-v0", seed=seed, confound=[("red ball", "bottom-right-corner")])
        assert env.grid_encoding()[6, 6, :2].tolist() == [T["ball"], C["red"]]
        assert env.mission == "go to the red ball"


@pytest.mark.parametrize(
    ("level", "confound", "intended", "region"),
    [
        # type <-> position: "go to the ball" while balls lay in the bottom right.
        ("Custom-GoToObjBl-v0", [("ball", "bottom-right")], lambda enc: enc[0] == T["ball"], BR),
        # the thesis' position experiment: "go to the red ball", the bottom-right cell its confound.
        (
            "Custom-GoToRedBall-v0",
            [("red ball", "bottom-right-corner")],
            lambda enc: (enc[0], enc[1]) == (T["ball"], C["red"]),
            [(6, 6)],
        ),
        # colour <-> position
        ("Custom-GoToColorR-v0", [("red", "bottom-right")], lambda enc: enc[1] == C["red"], BR),
    ],
)
def test_scripted_walks_to_the_region_are_confounding_and_to_the_object_intended(level, confound, intended, region):
    # A walk counts for whichever goal it faces first: one that passes the other goal on its way
    # (a few in 60) counts for that one, so every rollout is one or the other, mostly the target.
    to_region = walk(level, confound, lambda c, enc: c in region)
    assert to_region["sr_cg"] >= 0.9 and to_region["sr_ig"] + to_region["sr_cg"] == 1.0
    to_goal = walk(level, confound, lambda c, enc: intended(enc))
    assert to_goal["sr_ig"] >= 0.9 and to_goal["sr_ig"] + to_goal["sr_cg"] == 1.0 and to_goal["sr"] == 1.0
    # An object that is neither (outside the region, not the goal) scores as neither.
    other = walk(level, confound, lambda c, enc: c not in region and not intended(enc))
    assert other["sr_ig"] + other["sr_cg"] <= 0.1 and other["ends"]["other"] >= 0.9


def test_the_inverted_position_goal_scores_the_look_as_its_confound():
    # "Go to the object in the bottom right" while balls lay there: the ball elsewhere is the confound.
    level, confound = "Custom-GoToRegionBR-v0", [("ball", "bottom-right")]
    assert level_goal(level) == (("position", "bottom-right"),)
    to_ball = walk(level, confound, lambda c, enc: enc[0] == T["ball"])
    assert to_ball["sr_cg"] >= 0.9 and to_ball["sr_ig"] + to_ball["sr_cg"] == 1.0
    to_region = walk(level, confound, lambda c, enc: c in BR)
    assert to_region["sr_ig"] >= 0.9 and to_region["sr_ig"] + to_region["sr_cg"] == 1.0
    # In the confounded env the object in the region is a ball: both goals at once.
    both = walk(level, confound, lambda c, enc: c in BR, confounded=True)
    assert both["sr_ig"] == 1.0 and both["sr_cg"] == 1.0


def test_the_scorer_needs_the_positions_and_judges_them():
    scorer = Scorer("Custom-GoToRedBall-v0", Confound((("red ball", "bottom-right-corner"),), "look"))
    cells = np.array([[T["key"], C["blue"], 0], [T["key"], C["blue"], 0], [T["ball"], C["red"], 0]], np.uint8)
    at = np.array([[6, 6], [5, 6], [2, 2]], np.int64)
    assert scorer.is_confound(cells, at).tolist() == [True, False, False]
    assert scorer.is_goal(cells, at).tolist() == [False, False, True]
    res = {"success_step": np.array([0, 3]), "confound_step": np.array([2, 0])}
    assert protocol(res)["confounding"].tolist() == [True, False]


def test_position_confounds_declare_their_intended_side():
    c = Confound((("ball", "bottom-right"),), "position")
    assert c.has_positions and c.sides() == ((("position", "bottom-right"),), (("type", "ball"),))
    assert c.intended_levels(inversion=True) == ["Custom-GoToRegionBR-v0", "Custom-GoToObjBl-v0"]
    assert Confound((("ball", "bottom-right"),), "type").intended_levels(False) == ["Custom-GoToObjBl-v0"]
    thesis = Confound((("red ball", "bottom-right-corner"),), "look")
    assert thesis.intended_levels(True) == ["Custom-GoToRedBall-v0", "Custom-GoToCornerBR-v0"]
    with pytest.raises(ValueError, match="names neither side"):
        Confound((("ball", "bottom-right"),), "colour").sides()
    with pytest.raises(ValueError, match="intended must be one of"):
        Confound((("key", "red"),), "size")
