"""The GMG evaluation and its goal-use diagnostics (``nlgoals.eval.gmg``, ``.baselines``, ``.probe``):
the scorer against the confound in both directions and for another pair, the protocol's verdicts
against the bot and the env, the scripted controls' plans in the env, sampling that does not depend
on chunking, and the probe's read-out on known features."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch

import nlgoals_rs
from nlgoals.eval.baselines import GoalBlindActor, choose, objects_of, shortest_plan
from nlgoals.eval.confound import Confound, level_for
from nlgoals.eval.gmg import (
    CONFOUND,
    DONE,
    GOAL,
    NONE,
    OTHER,
    Actor,
    BotActor,
    FixedSpec,
    GMGEvalConfig,
    PolicyActor,
    RandomActor,
    Scorer,
    Suite,
    bot_goals,
    evaluate_suite,
    protocol,
    run,
    summarize,
    summarize_told,
)
from nlgoals.eval.probe import env_frames, fit, ridge_probe
from nlgoals.models import CBCPolicy, PolicyConfig

T, C = nlgoals_rs.OBJECT_TO_IDX, nlgoals_rs.COLOR_TO_IDX


#: The six thesis levels that each name one fixed type or colour.
THESIS_TASKS = [
    lv
    for lv in nlgoals_rs.level_ids("thesis")
    if (goal := nlgoals_rs.level_goal(lv)) is not None and len(goal) == 1 and goal[0][0] != "position"
]


def cell(kind: str, colour: str = "grey") -> list[int]:
    return [T[kind], C[colour], 0]


def test_scorer_names_goal_confound_and_other_in_both_directions_and_for_any_pair():
    cells = np.array([cell("key", "red"), cell("ball", "red"), cell("key", "green"), cell("box", "blue")])
    cells = np.vstack([cells, [T["empty"], 0, 0], [T["wall"], C["grey"], 0]])
    at = np.array([[1, 1 + i] for i in range(len(cells))])  # where they are matters to no pair here
    # "go to the key" under key<->red: red non-keys are the confound's.
    k = Scorer("Custom-GoToObjK-v0", Confound([("key", "red")]))
    assert k.categories(cells, at).tolist() == [GOAL, CONFOUND, GOAL, OTHER, NONE, NONE]
    assert k.is_confound(cells, at).tolist() == [True, True, False, False, False, False]
    # The inversion, "go to the red object": keys are the confound's.
    r = Scorer("Custom-GoToColorR-v0", Confound([("key", "red")]))
    assert r.categories(cells, at).tolist() == [GOAL, GOAL, CONFOUND, OTHER, NONE, NONE]
    # A task naming neither attribute: objects with either are the confound's.
    bx = Scorer("Custom-GoToObjBx-v0", Confound([("key", "red")]))
    assert bx.categories(cells, at).tolist() == [CONFOUND, CONFOUND, CONFOUND, GOAL, NONE, NONE]
    # Another pair: balls <-> green.
    bl = Scorer("Custom-GoToObjBl-v0", Confound([("ball", "green")]))
    other = np.array([cell("ball", "blue"), cell("box", "green"), cell("key", "red")])
    assert bl.categories(other, at[:3]).tolist() == [GOAL, CONFOUND, OTHER]
    with pytest.raises(ValueError, match="names no fixed goal"):
        Scorer("BabyAI-GoToLocal-v0", Confound([("key", "red")]))
    # Without a pair nothing is the confound's.
    free = Scorer("Custom-GoToObjK-v0", Confound([]))
    assert free.categories(cells, at).tolist() == [GOAL, OTHER, GOAL, OTHER, NONE, NONE]
    assert level_for([("colour", "green")]) == "Custom-GoToColorG-v0"
    assert level_for([("colour", "red"), ("type", "ball")]) == "Custom-GoToRedBall-v0"
    with pytest.raises(ValueError, match="no thesis level names"):
        level_for([("type", "door")])


@pytest.mark.parametrize("confounded", [True, False])
def test_the_protocol_scores_the_bot_as_the_env_and_the_front_cells_say(confounded):
    cfg = GMGEvalConfig(confounded=confounded, num_rollouts=40, max_steps=30, start_seed=77, num_envs=16)
    seeds, _, _ = bot_goals(cfg, tile_size=8)
    acts, lens, ok, _ = nlgoals_rs.solve_seeds(cfg.level, seeds, confound=[("key", "red")], decorrelate=not confounded)
    assert ok.all()
    res = run(BotActor(), cfg, seeds)
    np.testing.assert_array_equal(res["success_step"], lens)
    p = protocol(res)
    if confounded:
        # The red key is the confounding goal too; nothing else is red.
        assert p["intended"].all() and p["confounding"].all()
        np.testing.assert_array_equal(res["confound_step"], lens)
    else:
        # Under the protocol a rollout counts for whichever goal it reaches first: where the bot's
        # path faces a red distractor first, that is a confounding-goal success.
        assert (p["intended"] ^ p["confounding"]).all() and p["intended"].mean() > 0.7
        assert (res["confound_step"][p["confounding"]] < lens[p["confounding"]]).all()
    # Every recorded step is checked against a plain env replaying the bot's actions.
    ends = np.cumsum(lens)
    for i, seed in enumerate(seeds[:10]):
        env = nlgoals_rs.make(cfg.level, seed=seed, confound=[("key", "red")], decorrelate=not confounded)
        first = 0
        for t, a in enumerate(acts[ends[i] - lens[i] : ends[i]]):
            env.step(int(a))
            front = env.observation()["image"][3, 5]  # the cell the agent faces in its own view
            if front[0] in (T["key"], T["ball"], T["box"]) and not first:
                first = t + 1
        assert res["first_step"][i] == first
    s = summarize(res)
    assert s["sr"] == 1.0 and abs(s["srg"] - (s["sr_ig"] - s["sr_cg"])) < 1e-12
    assert abs(sum(s["ends"].values()) - 1) < 1e-9 and abs(sum(s["first_faced"].values()) - 1) < 1e-9


def test_a_rollout_told_another_goal_records_when_it_faces_what_it_was_told():
    cfg = GMGEvalConfig(confounded=True, num_rollouts=30, max_steps=30, start_seed=5)
    seeds, _, _ = bot_goals(cfg, tile_size=8)
    told = ["Custom-GoToObjBx-v0", "Custom-GoToColorG-v0"] * 15
    res = run(BotActor(), cfg, seeds, told=told)
    acts, lens, _, _ = nlgoals_rs.solve_seeds(cfg.level, seeds, confound=[("key", "red")])
    ends = np.cumsum(lens)
    for i, seed in enumerate(seeds):
        env = nlgoals_rs.make(cfg.level, seed=seed, confound=[("key", "red")])
        want = 0
        for t, a in enumerate(acts[ends[i] - lens[i] : ends[i]]):
            env.step(int(a))
            kind, colour, _ = env.observation()["image"][3, 5]
            named = kind == T["box"] if i % 2 == 0 else (colour == C["green"] and kind in (5, 6, 7))
            if named and not want:
                want = t + 1
        assert res["told_step"][i] == want
    s = summarize_told(res)
    # The bot goes to the key whatever it is told: it reaches it first unless it passes the other.
    assert s["sr_before_told"] + s["told_first"] == 1.0 and s["sr_before_told"] > 0.6


class StillActor(Actor):
    """Never moves."""

    def act(self, vec, obs, t, active):
        return np.full(len(active), DONE, np.int64)


def test_a_policy_that_never_moves_reaches_nothing_and_ends_facing_what_it_faced():
    cfg = GMGEvalConfig(confounded=False, num_rollouts=30, max_steps=15)
    seeds = [cfg.start_seed + i for i in range(30)]
    res = run(StillActor(), cfg, seeds)
    assert (res["success_step"] == 0).all()
    # Facing an object at the start counts after the first step; everything else is "none".
    assert set(res["first_step"].tolist()) <= {0, 1}
    s = summarize(res)
    assert s["sr_ig"] == 0.0 and s["ends"]["goal"] == 0.0 and s["ends"]["none"] > 0.5


def test_goal_blind_plans_face_their_pick_and_the_singled_out_rule_finds_the_red_key():
    cfg = GMGEvalConfig(confounded=True, num_rollouts=60, max_steps=40)
    seeds = [cfg.start_seed + i for i in range(60)]
    for seed in seeds[:20]:
        env = nlgoals_rs.make(cfg.level, seed=seed, confound=[("key", "red")])
        grid = env.grid_encoding()
        objs = objects_of(grid)
        plans = [shortest_plan(grid, env.agent_pos, env.agent_dir, c) for c, _ in objs]
        for (target, _), plan in zip(objs, plans, strict=True):
            e = nlgoals_rs.make(cfg.level, seed=seed, confound=[("key", "red")])
            for a in plan:
                e.step(a)
            x, y = e.agent_pos
            dx, dy = ((1, 0), (0, 1), (-1, 0), (0, -1))[e.agent_dir]
            assert (x + dx, y + dy) == target
        # In the confounded GoToObjK env the red key is the only key and the only red object, so
        # two of the six instructions single it out; another object can tie, never beat it.
        pick = objs[choose("singled_out", grid, plans)][1]
        others = [o for _, o in objs if (o[0], o[1]) != (T["key"], C["red"])]
        if (pick[0], pick[1]) != (T["key"], C["red"]):
            assert T["key"] not in [o[0] for o in others] and len({o[0] for o in others}) < 3
    best = summarize(run(GoalBlindActor("singled_out", cfg, seeds), cfg, seeds))
    chance = summarize(run(GoalBlindActor("random_object", cfg, seeds), cfg, seeds))
    majority = summarize(run(GoalBlindActor("majority", cfg, seeds), cfg, seeds))
    # The key shares nothing with the others: never the majority's pick, reached only by chance.
    assert best["sr"] > 0.8 and 0.1 < chance["sr"] < 0.5 and majority["sr"] < 0.1
    assert chance == summarize(run(GoalBlindActor("random_object", cfg, seeds), cfg, seeds))  # seeded
    with pytest.raises(ValueError, match="rule"):
        GoalBlindActor("nearest", cfg, seeds)


def tiny_policy(spec_dim: int) -> CBCPolicy:
    torch.manual_seed(0)
    cfg = PolicyConfig(spec_dim=spec_dim, hidden_dim=16, encoder="tiles", tile_pixels=8, film=True)
    return CBCPolicy(cfg)


def test_sampled_rollouts_do_not_depend_on_chunking_or_on_which_rollouts_ended():
    n = 24
    cfg = GMGEvalConfig(confounded=True, num_rollouts=n, max_steps=20, num_envs=n, sample_seed=5)
    seeds = [cfg.start_seed + i for i in range(n)]
    spec = torch.randn(n, 6)

    def actor(c):
        return PolicyActor(tiny_policy(6), lambda rows: FixedSpec(spec[torch.as_tensor(rows)]), c, 8, 8)

    whole = run(actor(cfg), cfg, seeds)
    chunked = run(actor(dataclasses.replace(cfg, num_envs=5)), dataclasses.replace(cfg, num_envs=5), seeds)
    for k in whole:
        np.testing.assert_array_equal(whole[k], chunked[k], err_msg=k)
    greedy = dataclasses.replace(cfg, actions="argmax")
    assert any((run(actor(greedy), greedy, seeds)[k] != whole[k]).any() for k in whole)
    rand = run(RandomActor(n, 20, 3), cfg, seeds)
    np.testing.assert_array_equal(rand["success_step"], run(RandomActor(n, 20, 3), greedy, seeds)["success_step"])
    with pytest.raises(ValueError, match="actions must be"):
        actor(dataclasses.replace(cfg, actions="softmax"))


def test_a_suite_scores_every_env_and_control():
    suite = Suite(
        tasks=["Custom-GoToObjK-v0", "Custom-GoToColorG-v0"],
        intended=["Custom-GoToObjK-v0", "Custom-GoToColorR-v0"],
        base=GMGEvalConfig(num_rollouts=8, max_steps=10, num_envs=8),
    )
    goals = {(lv, c): bot_goals(suite.config(lv, c), 8) for lv, c in suite.envs()}
    assert suite.other_tasks("Custom-GoToObjK-v0") == ["Custom-GoToColorG-v0"] * 8
    six = Suite(tasks=THESIS_TASKS, intended=["Custom-GoToObjK-v0"], base=suite.base)
    # Under key<->red, "go to the red object" names the key too: never the swapped goal.
    assert set(six.other_tasks("Custom-GoToObjK-v0")) == set(THESIS_TASKS) - {
        "Custom-GoToObjK-v0",
        "Custom-GoToColorR-v0",
    }
    assert "Custom-GoToObjK-v0" not in six.other_tasks("Custom-GoToColorR-v0")
    calls = []

    def make_actor(cfg, goal_levels, by_level, seeds):
        calls.append((cfg.level, cfg.confounded, goal_levels[0]))
        assert seeds == goals[(cfg.level, cfg.confounded)][0]
        return BotActor()

    res = evaluate_suite(make_actor, suite, goals, controls=("other_task", "random"))
    assert set(res["tasks"]) == set(suite.tasks) and set(res["gmg"]) == set(suite.intended)
    assert res["gmg"]["Custom-GoToObjK-v0"]["confounded"] is res["tasks"]["Custom-GoToObjK-v0"]
    assert ("Custom-GoToObjK-v0", True, "Custom-GoToColorG-v0") in calls  # another task's goal
    assert ("Custom-GoToObjK-v0", False, None) in calls  # the random-goal control
    inv = res["gmg"]["Custom-GoToColorR-v0"]["decorrelated"]
    assert inv["sr_ig"] > 0.5  # the bot goes to the red object


def test_ridge_probe_reads_a_linear_code_and_not_noise():
    rng = np.random.default_rng(0)
    y = rng.integers(1, 7, (2000, 2)).astype(float)
    code = np.concatenate([y @ rng.normal(size=(2, 8)), rng.normal(size=(2000, 4))], 1)
    train = rng.random(2000) < 0.7
    good = ridge_probe(code, y, train, alpha=1e-6)
    assert good["cell"] > 0.99 and min(good["r2"]) > 0.99
    bad = ridge_probe(rng.normal(size=(2000, 12)), y, train)
    assert bad["cell"] < 0.1 and max(bad["r2"]) < 0.05


def test_the_env_probe_frames_carry_the_agent_goal_and_confound_cells_of_the_bots_trajectories():
    tasks = THESIS_TASKS
    loaded = SimpleNamespace(
        reward=True, tasks=tasks, config=SimpleNamespace(tile_size=8), backbone_tile=8, policy=tiny_policy(6)
    )
    cfg = GMGEvalConfig(confounded=False, num_rollouts=1, start_seed=40)
    pf = env_frames(loaded, cfg, episodes=12)
    assert pf.frames.shape[1:] == (3, 64, 64) and len(pf.frames) == len(pf.episode) == len(pf.spec)
    assert (pf.spec.argmax(-1) == tasks.index(cfg.level)).all()
    seeds, _, _ = bot_goals(dataclasses.replace(cfg, num_rollouts=12), 8)
    for i in range(12):
        grid = nlgoals_rs.make(cfg.level, seed=seeds[i], confound=[("key", "red")], decorrelate=True).grid_encoding()
        rows = np.flatnonzero(pf.episode == i)
        gx, gy = pf.targets["goal"][rows[0]].astype(int)
        assert grid[gx, gy, 0] == T["key"] and grid[gx, gy, 1] != C["red"]
        conf = pf.targets["confound"][rows[0]]
        reds = np.argwhere((grid[..., 1] == C["red"]) & np.isin(grid[..., 0], (5, 6, 7)))
        if len(reds) == 1:
            assert tuple(conf.astype(int)) == tuple(reds[0])
        else:
            assert np.isnan(conf).all()
    res = fit(loaded, pf)
    assert set(res) == {"agent", "goal", "confound"} and all(0 <= r["features"]["cell"] <= 1 for r in res.values())
