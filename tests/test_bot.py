"""Our BabyAI bot against Minigrid's `BabyAIBot`: the same action at every step on the same seeds,
the same failures where Minigrid's bot crashes (an error instead of a hang where it loops), the
same advice after off-plan actions, and the API around it (solve, bot_action, VecEnv)."""

from __future__ import annotations

import pickle
import random

import gymnasium as gym
import numpy as np
import pytest
from minigrid.core.grid import Grid
from minigrid.envs.babyai.core.verifier import GoToInstr, ObjDesc
from minigrid.utils.baby_ai_bot import BabyAIBot
from minigrid_bot import Episode, minigrid_env, quiet_reset, replan_or_failure, run_bot

import nlgoals_rs

LEVELS = nlgoals_rs.level_ids("minigrid")
THESIS = nlgoals_rs.level_ids("thesis")
#: Levels the issue asks for 1000 seeds on (the thesis' base levels).
LONG = {"BabyAI-GoToObj-v0", "BabyAI-GoToLocal-v0", "BabyAI-PickupDist-v0", "BabyAI-PickupLoc-v0",
        "BabyAI-PutNextLocal-v0"}  # fmt: skip
#: Levels where Minigrid's bot loops forever on some seeds; each loop costs a timeout there.
HANGS = {"BabyAI-GoToImpUnlock-v0", "BabyAI-Unlock-v0", "BabyAI-UnlockToUnlock-v0"}

#: Minigrid's failure (see minigrid_bot.Episode.failure) -> the error kinds ours may report.
SAME_FAILURE = {
    "assertion": {"assertion", "no_matching_object", "nothing_to_explore"},
    "type_error": {"no_drop_position"},
    "hang": {"replan_limit"},
    "disappeared_box": {"disappeared_box"},
}


def seeds_for(level_id: str, slow: bool = False) -> range:
    if level_id in HANGS:
        return range(200) if slow else range(40)
    if slow:
        return range(1000)
    return range(1000) if level_id in LONG else range(200)


def assert_same_episode(ours: dict, ref: Episode, ctx: str) -> None:
    np.testing.assert_array_equal(ours["actions"], np.array(ref.actions, np.uint8), err_msg=ctx)
    assert list(ours["rewards"]) == ref.rewards, ctx
    assert (ours["terminated"], ours["truncated"]) == (ref.terminated, ref.truncated), ctx
    if ref.failure is None:
        assert ours["error"] is None, f"{ctx}: ours failed ({ours['error']}), Minigrid's bot did not"
    else:
        assert ours["error_kind"] in SAME_FAILURE[ref.failure], f"{ctx}: Minigrid {ref.failure}, ours {ours}"
    assert ours["success"] == ref.success, ctx


def compare_level(level_id: str, seeds: range) -> None:
    mg, ours = minigrid_env(level_id), nlgoals_rs.make(level_id, seed=0)
    for seed in seeds:
        quiet_reset(mg, seed)
        ours.reset(seed=seed)
        assert_same_episode(ours.solve(), run_bot(mg), f"{level_id} seed {seed}")


@pytest.mark.parametrize("level_id", LEVELS)
def test_bot_plays_exactly_like_minigrids_bot(level_id):
    compare_level(level_id, seeds_for(level_id))


@pytest.mark.slow
@pytest.mark.parametrize("level_id", LEVELS)
def test_bot_plays_exactly_like_minigrids_bot_1000_seeds(level_id):
    seeds = seeds_for(level_id, slow=True)
    compare_level(level_id, range(seeds_for(level_id).stop, seeds.stop))


HALVES = {"top": (1, 2, 3), "bottom": (4, 5, 6), "left": (1, 2, 3), "right": (4, 5, 6)}
EDGES = {"top": 1, "bottom": 6, "left": 1, "right": 6}
#: The interior cells of the 8x8 thesis room each position goal names (Minigrid has no such goal).
REGION_CELLS = {
    **{
        f"{v}-{h}": [(x, y) for x in HALVES[h] for y in HALVES[v]] for v in ("top", "bottom") for h in ("left", "right")
    },
    **{f"{v}-{h}-corner": [(EDGES[h], EDGES[v])] for v in ("top", "bottom") for h in ("left", "right")},
}


def minigrid_twin(ours: nlgoals_rs.GridEnv, region: str | None = None) -> gym.Env:
    """A Minigrid env in the state of one of our single-room "go to" levels (the thesis levels have
    no Minigrid id): the grid, the agent and the instruction are injected into a GoToLocal env. A
    position goal (``region``) becomes a description of the one object there, restricted to it."""
    mg = minigrid_env("BabyAI-GoToLocal-v0")
    quiet_reset(mg, 0)
    assert (mg.width, mg.height) == (ours.width, ours.height)
    mg.grid, _ = Grid.decode(ours.grid_encoding())
    mg.agent_pos, mg.agent_dir, mg.carrying = ours.agent_pos, ours.agent_dir, None
    if region is not None:
        enc = ours.grid_encoding()
        (goal,) = [c for c in REGION_CELLS[region] if enc[c][0] in (5, 6, 7)]  # key, ball, box
        obj = mg.grid.get(*goal)
        mg.instrs = GoToInstr(ObjDesc(obj.type, obj.color))
        mg.instrs.reset_verifier(mg)
        mg.instrs.desc.obj_set, mg.instrs.desc.obj_poss = [obj], [goal]
        mg.step_count, mg.max_steps = 0, ours.max_steps
        return mg
    words = ours.mission.split()[3:]  # "go to the|a [colour] type|object"
    kind = None if words[-1] == "object" else words[-1]
    color = words[0] if len(words) == 2 else None
    mg.instrs = GoToInstr(ObjDesc(kind, color))
    mg.instrs.reset_verifier(mg)
    mg.mission = mg.instrs.surface(mg)
    assert mg.mission == ours.mission
    mg.step_count, mg.max_steps = 0, ours.max_steps
    return mg


@pytest.mark.parametrize("level_id", THESIS)
def test_bot_on_the_thesis_levels_plays_like_minigrids_bot_on_the_same_state(level_id):
    ours = nlgoals_rs.make(level_id, seed=0)
    goal = dict(nlgoals_rs.level_goal(level_id) or [])
    for seed in range(1000):
        ours.reset(seed=seed)
        ref = run_bot(minigrid_twin(ours, goal.get("position")))
        assert ref.success  # single rooms: the bot always gets there
        assert_same_episode(ours.solve(), ref, f"{level_id} seed {seed}")


def test_bot_on_a_confounded_thesis_level_plays_like_minigrids_bot():
    ours = nlgoals_rs.make("Custom-GoToObj-v0", seed=0, confound=[("key", "red")])
    for seed in range(300):
        ours.reset(seed=seed)
        ref = run_bot(minigrid_twin(ours))  # before ours moves
        assert_same_episode(ours.solve(), ref, f"seed {seed}")


ADVICE_LEVELS = ["BabyAI-GoToLocal-v0", "BabyAI-PutNextLocal-v0", "BabyAI-Pickup-v0", "BabyAI-UnblockPickup-v0",
                 "BabyAI-UnlockLocal-v0", "BabyAI-BlockedUnlockPickup-v0", "BabyAI-OpenDoorsOrderN4-v0",
                 "BabyAI-KeyCorridorS3R2-v0", "BabyAI-SynthLoc-v0", "BabyAI-BossLevel-v0"]  # fmt: skip


@pytest.mark.parametrize("level_id", ADVICE_LEVELS)
def test_advice_after_off_plan_actions_matches_minigrids_bot(level_id):
    """DAgger-style use: a learner that often ignores the advice. Minigrid's bot is told the action
    actually taken (`replan(action_taken)`); ours follows the env's steps. Every suggestion, and
    every failure (e.g. after the learner opened a box), must agree."""
    mg, ours = minigrid_env(level_id), nlgoals_rs.make(level_id, seed=0)
    compared = 0
    for seed in range(30):
        quiet_reset(mg, seed)
        ours.reset(seed=seed)
        bot, rng, taken = BabyAIBot(mg), random.Random(seed), None
        for t in range(mg.max_steps):
            ctx = f"{level_id} seed {seed} step {t}"
            advice, failure = replan_or_failure(bot, taken)
            try:
                got = ours.bot_action()
            except nlgoals_rs.BotError as e:
                assert failure is not None and e.kind in SAME_FAILURE[failure], f"{ctx}: ours {e}, Minigrid {failure}"
                break
            assert failure is None, f"{ctx}: Minigrid's bot failed ({failure}), ours suggested {got}"
            assert got == int(advice), ctx
            compared += 1
            taken = rng.randrange(6) if rng.random() < 0.3 else got
            _, r_mg, te, tr, _ = mg.step(taken)
            _, r, te2, tr2, _ = ours.step(taken)
            assert (r, te2, tr2) == (r_mg, te, tr), ctx
            if te or tr:
                break
    assert compared > 100


def test_solve_on_a_seed_where_minigrids_bot_hangs_ends_with_an_error():
    # UnlockToUnlock: the door whose key lies in the far room is nearer than the other (spec §7.7).
    env = nlgoals_rs.make("BabyAI-UnlockToUnlock-v0", seed=0)
    kinds = set()
    for seed in range(20):
        env.reset(seed=seed)
        result = env.solve()
        assert result["success"] or result["error_kind"] == "replan_limit", result
        kinds.add(result["error_kind"])
    assert "replan_limit" in kinds and None in kinds


def test_bot_error_names_its_kind():
    env = nlgoals_rs.make("BabyAI-KeyInBox-v0", seed=0)  # the only key is inside a box
    result = env.solve()  # walks to the locked door, then looks for its key
    assert result["error_kind"] == "no_matching_object" and not result["terminated"]
    assert "no object on the grid matches" in result["error"]
    for _ in range(2):  # stays failed until the next reset
        with pytest.raises(nlgoals_rs.BotError, match="no object on the grid matches") as info:
            env.bot_action()
        assert info.value.kind == "no_matching_object"
    env.reset(seed=0)
    assert env.bot_action() in range(6)
    env = nlgoals_rs.make("BabyAI-PutNextS5N2Carrying-v0", seed=0)
    assert env.solve()["error_kind"] == "nothing_to_explore"


def test_opening_a_box_is_a_disappeared_box_error():
    env = nlgoals_rs.make("BabyAI-PutNextLocal-v0", seed=0)
    for seed in range(200):
        env.reset(seed=seed)
        env.bot_action()
        # Walk until a box is in front, then open it against the advice.
        for _ in range(env.max_steps):
            x, y = env.agent_pos
            dx, dy = [(1, 0), (0, 1), (-1, 0), (0, -1)][env.agent_dir]
            front = env.grid_encoding()[x + dx, y + dy]
            if front[0] == nlgoals_rs.OBJECT_TO_IDX["box"]:
                env.step(nlgoals_rs.ACTIONS["toggle"])
                with pytest.raises(nlgoals_rs.BotError) as info:
                    env.bot_action()
                assert info.value.kind == "disappeared_box"
                return
            _, _, te, tr, _ = env.step(env.bot_action())
            if te or tr:
                break
    pytest.fail("no box was ever in front of the agent")


def test_bot_action_is_stable_until_the_env_steps_and_restarts_on_reset():
    env = nlgoals_rs.make("BabyAI-PutNextLocal-v0", seed=3)
    assert env.bot_plan() == []
    first = env.bot_action()
    assert env.bot_action() == first and env.bot_action() == first
    plan = env.bot_plan()
    assert plan and all(isinstance(s, str) for s in plan) and plan[0] == "Drop"
    env.reset(seed=3)
    assert env.bot_plan() == []
    assert env.bot_action() == first


def test_bot_needs_a_level():
    enc = np.zeros((5, 5, 3), np.uint8)
    enc[..., 0] = nlgoals_rs.OBJECT_TO_IDX["empty"]
    enc[0, :, 0] = enc[-1, :, 0] = enc[:, 0, 0] = enc[:, -1, 0] = nlgoals_rs.OBJECT_TO_IDX["wall"]
    env = nlgoals_rs.GridEnv.from_encoding(enc, (2, 2), 0)
    for call in (env.bot_action, env.solve, env.bot_plan):
        with pytest.raises(ValueError, match="needs a BabyAI level"):
            call()


def test_solve_continues_from_the_current_state():
    env = nlgoals_rs.make("BabyAI-GoTo-v0", seed=11)
    full = env.solve()
    env.reset(seed=11)
    first = [env.bot_action()]
    env.step(first[0])
    rest = env.solve()
    assert first + list(rest["actions"]) == list(full["actions"])
    assert rest["success"] == full["success"]


def test_vec_env_bot_actions_match_each_env_and_drive_whole_episodes():
    level, n = "BabyAI-GoToObjMazeS4-v0", 16
    vec = nlgoals_rs.VecEnv(level, n, seed=100)
    singles = [nlgoals_rs.make(level, seed=100 + i) for i in range(n)]
    expected = [s.solve() for s in singles]
    played: list[list[int]] = [[] for _ in range(n)]
    done = np.zeros(n, bool)
    out = np.empty(n, np.int64)
    for _ in range(max(len(e["actions"]) for e in expected)):
        actions = vec.bot_actions(out)
        assert actions is out and (actions >= 0).all()
        for i in np.flatnonzero(~done):
            played[i].append(int(actions[i]))
        _, _, te, tr, _ = vec.step(actions)
        done |= te | tr
        if done.all():
            break
    assert done.all()
    for i in range(n):
        assert played[i] == list(expected[i]["actions"]), i
        assert vec.bot_error(i) is None
    with pytest.raises(ValueError, match="num_envs"):
        vec.bot_actions(np.empty(3, np.int64))
    with pytest.raises(IndexError, match="out of range"):
        vec.bot_error(n)


def test_vec_env_marks_failed_bots():
    vec = nlgoals_rs.VecEnv("BabyAI-KeyInBox-v0", 4, seed=0)  # the bot fails at the locked door
    for _ in range(100):
        actions = vec.bot_actions()
        failed = np.flatnonzero(actions == -1)
        if len(failed):
            assert "no object on the grid matches" in vec.bot_error(int(failed[0]))
            ok = np.flatnonzero(actions >= 0)
            assert all(vec.bot_error(int(i)) is None for i in ok)
            return
        vec.step(actions)
    pytest.fail("the bot never failed on KeyInBox")


def test_gymnasium_env_offers_the_bot_and_pickles_it_mid_episode():
    env = gym.make("nlgoals/BabyAI-UnblockPickup-v0").unwrapped
    env.reset(seed=5)
    for _ in range(3):  # some steps before the bot is asked
        env.step(nlgoals_rs.ACTIONS["left"])
    actions = []
    for _ in range(10):
        actions.append(env.bot_action())
        env.step(actions[-1])
    clone = pickle.loads(pickle.dumps(env))
    assert clone.bot_action() == env.bot_action()
    assert list(clone.solve()["actions"]) == list(env.solve()["actions"])


FIXED_LEVELS = ["BabyAI-PutNextS5N2Carrying-v0", "BabyAI-PutNextS7N4Carrying-v0", "BabyAI-KeyInBox-v0",
                "BabyAI-UnlockToUnlock-v0"]  # fmt: skip


@pytest.mark.parametrize("level_id", FIXED_LEVELS)
def test_fixed_mode_solves_what_minigrids_bot_cannot(level_id):
    env = nlgoals_rs.make(level_id, seed=0)
    assert env.bot_mode == "faithful"
    env.bot_mode = "fixed"
    for seed in range(100):
        env.reset(seed=seed)
        result = env.solve()
        assert result["success"], (seed, result)
    assert env.bot_mode == "fixed"


def test_bot_mode_is_validated_and_setting_it_restarts_the_bot():
    env = nlgoals_rs.make("BabyAI-GoToLocal-v0", seed=0)
    with pytest.raises(ValueError, match="'faithful' or 'fixed'"):
        env.bot_mode = "clever"
    with pytest.raises(ValueError, match="'faithful' or 'fixed'"):
        nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", 2, bot_mode="clever")
    env.bot_action()
    assert env.bot_plan()
    env.bot_mode = "fixed"
    assert env.bot_plan() == []


def test_solve_seeds_equals_one_solve_per_fresh_env():
    level = "BabyAI-SynthLoc-v0"  # LevelGen: its remembered locked room must not leak across seeds
    seeds = list(range(40))
    actions, lengths, success, kinds = nlgoals_rs.solve_seeds(level, seeds)
    assert len(lengths) == len(success) == len(kinds) == len(seeds) and lengths.sum() == len(actions)
    for seed, acts, ok, kind in zip(seeds, np.split(actions, np.cumsum(lengths)[:-1]), success, kinds, strict=True):
        ref = nlgoals_rs.make(level, seed=seed).solve()
        np.testing.assert_array_equal(acts, ref["actions"], err_msg=str(seed))
        assert (ok, kind) == (ref["success"], ref["error_kind"])
    _, _, success, kinds = nlgoals_rs.solve_seeds("BabyAI-KeyInBox-v0", range(5), bot_mode="fixed")
    assert success.all() and kinds == [None] * 5
    with pytest.raises(ValueError, match="unknown level"):
        nlgoals_rs.solve_seeds("BabyAI-Nope-v0", [0])
