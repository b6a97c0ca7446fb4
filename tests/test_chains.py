"""CALVIN's long-horizon chains (spec §4.4, ``nlgoals.eval.chains``): the 192 symbolic starts, the task
table, sampled chains (pinned to the output of CALVIN's own ``get_sequences``), and the physical
starts in ``TabletopEnv``: they rest where placed, and the scripted expert solves the chains' first
tasks from them."""

from __future__ import annotations

import collections
import hashlib
import itertools
import json

import numpy as np
import pytest

import nlgoals_rs
from nlgoals.eval import chains

#: sha256 of ``json.dumps([[list(state.items()), list(tasks)], ...])`` over CALVIN's
#: ``get_sequences(n)`` (mees/calvin ``multistep_sequences.py``, run with numpy 2.4).
CALVIN_SHA256 = {
    1000: "4121d62cea846bd5a80cf9309b27240dbd8b2a21a5ba02f311f39df01819e86d",
    50: "b35bb4bedafcd28e1682630c8d730ef60ffe5d4acaac74d87bfa20e0028f48a4",
}
#: sha256 of ``json.dumps([scene_obs.tolist(), ...])`` over the 192 states from CALVIN's own
#: ``get_env_state_for_initial_condition`` (``evaluation/utils.py``), its pyhash stood in for by ``chains.fnv1_32``.
CALVIN_SCENE_OBS_SHA256 = "bc1b431f859b00d479d3095b687d52239dc16f0e7fe25c254e9e338ea05fc87e"
#: A relative action that holds the arm still with the gripper open.
STILL = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
#: CALVIN's steps per subtask.
EP_LEN = 360


def digest(seqs) -> str:
    return hashlib.sha256(json.dumps([[list(s.items()), list(q)] for s, q in seqs]).encode()).hexdigest()


def layout(state: dict) -> tuple:
    return tuple(state[f"{b}_block"] for b in chains.BLOCKS)


@pytest.fixture(scope="module")
def sequences() -> list[tuple[dict, list[str]]]:
    return chains.sample_sequences(1000)


# Symbolic start states.


def test_there_are_192_start_states_in_calvins_order():
    states = chains.symbolic_start_states()
    assert len(states) == 192
    assert all(tuple(s) == chains.STATE_KEYS for s in states)
    assert len({tuple(s.values()) for s in states}) == 192
    for s in states:
        places = layout(s)
        assert s["grasped"] == 0 and places.count("table") in (1, 2)
        assert places.count("slider_left") <= 1 and places.count("slider_right") <= 1
        assert all(s[k] in chains.START_VALUES[k] for k in chains.STATE_KEYS)
    # 12 block layouts, each with all 16 door/drawer/light settings.
    by_layout = collections.Counter(layout(s) for s in states)
    assert len(by_layout) == 12 and set(by_layout.values()) == {16}
    # Product order (led outermost, pink innermost): the index is the sampling seed.
    rank = [tuple(chains.START_VALUES[k].index(s[k]) for k in chains.STATE_KEYS) for s in states]
    assert rank == sorted(rank)
    assert states[0] == {
        "led": 0,
        "lightbulb": 0,
        "slider": "right",
        "drawer": "closed",
        "red_block": "table",
        "blue_block": "table",
        "pink_block": "slider_right",
        "grasped": 0,
    }


def test_the_layout_seed_hashes_str_of_the_values_as_pyhash_does():
    # pyhash's own test vectors for fnv1_32: bytes, bytes seeded with a previous hash, and a str.
    assert chains.fnv1_32(b"test") == 3698262380
    assert chains.fnv1_32(b"test", basis=3698262380) == 660137056
    assert chains.fnv1_32("test".encode("utf-16-le")) == 3910690890
    states = chains.symbolic_start_states()
    for s in states:
        assert chains.state_repr(s) == str(s.values())
    # The seed ignores the caller's key order and numpy scalars.
    s = states[77]
    shuffled = {k: np.int64(v) if isinstance(v, int) else v for k, v in reversed(s.items())}
    assert chains.layout_seed(shuffled) == chains.layout_seed(s)
    assert len({chains.layout_seed(s) for s in states}) == 192
    assert chains.layout_seed(states[0]) == 432992106


# The task table.


def test_the_task_table_covers_the_oracles_34_tasks_in_11_categories():
    assert sorted(chains.CALVIN_TASK_ORDER) == sorted(nlgoals_rs.tabletop_tasks())
    assert len(chains.CALVIN_TASK_ORDER) == 34 == len(set(chains.CALVIN_TASK_ORDER))
    assert list(chains.TASK_RULES) == list(chains.CALVIN_TASK_ORDER) == list(chains.TASK_CATEGORIES)
    groups = collections.defaultdict(set)
    for task, cat in chains.TASK_CATEGORIES.items():
        groups[chains.CATEGORY_NAMES[cat]].add(task)
    assert len(groups) == 11
    assert len(groups["rotate_push"]) == 12 and "push_into_drawer" not in groups["rotate_push"]
    assert groups["slider"] == {"move_slider_left", "move_slider_right"}
    assert groups["drawer"] == {"open_drawer", "close_drawer"}
    for place in ("table", "slider", "drawer"):
        assert groups[f"lift_{place}"] == {f"lift_{b}_block_{place}" for b in chains.BLOCKS}
    assert groups["place"] == {"place_in_slider", "place_in_drawer"}
    assert groups["lights"] == {f"turn_{x}_{y}" for x in ("on", "off") for y in ("lightbulb", "led")}
    assert [groups[g] for g in ("push_into_drawer", "stack", "unstack")] == [
        {"push_into_drawer"},
        {"stack_block"},
        {"unstack_block"},
    ]
    for rules in chains.TASK_RULES.values():
        for condition, effect in rules:
            assert set(condition) | set(effect) <= set(chains.STATE_KEYS)


def test_preconditions_and_effects():
    s0 = chains.symbolic_start_states()[0]  # red, blue on the table; pink in slider_right; door right
    # The door on the right covers the right compartment: pink can only be lifted once it moves.
    assert chains.successors(s0, "lift_pink_block_slider") == []
    s1 = chains.apply_task(s0, "move_slider_left")
    assert s1["slider"] == "left" and chains.apply_task(s1, "lift_pink_block_slider")["pink_block"] == "grasped"
    # Holding a block blocks everything but placing and stacking it.
    held = chains.apply_task(s0, "lift_red_block_table")
    assert held["red_block"] == "grasped" and held["grasped"] == 1
    for task in ("turn_on_led", "open_drawer", "rotate_blue_block_left", "lift_blue_block_table"):
        assert chains.successors(held, task) == []
    # CALVIN's quirk: placing with the door on the right names the right compartment.
    assert chains.apply_task(held, "place_in_slider")["red_block"] == "slider_right"
    assert chains.successors(held, "place_in_drawer") == []
    stacked = chains.apply_task(held, "stack_block")
    assert (stacked["red_block"], stacked["blue_block"], stacked["grasped"]) == ("stacked_top", "stacked_bottom", 0)
    unstacked = chains.apply_task(stacked, "unstack_block")
    assert (unstacked["red_block"], unstacked["blue_block"]) == ("table", "table")
    # Two blocks to stack on: two matching rules, which CALVIN rejects.
    two = chains.apply_task({**s0, "pink_block": "table"}, "lift_red_block_table")
    assert len(chains.successors(two, "stack_block")) == 2
    with pytest.raises(ValueError, match="2 matching"):
        chains.apply_task(two, "stack_block")
    # Pushing into the drawer needs the drawer open and the other two blocks in the slider.
    stowed = {**s0, "red_block": "slider_left"}
    assert chains.successors(stowed, "push_into_drawer") == []
    pushed = chains.apply_task({**stowed, "drawer": "open"}, "push_into_drawer")
    assert pushed["blue_block"] == "drawer" and chains.apply_task(pushed, "lift_blue_block_drawer")["grasped"] == 1
    assert chains.apply_task(s0, "turn_on_lightbulb")["lightbulb"] == 1
    assert chains.successors(s0, "turn_off_led") == []


# Sampled chains.


def test_sequences_are_split_over_the_states_as_calvin_does(sequences):
    assert len(sequences) == 1000
    states = chains.symbolic_start_states()
    per_state = collections.Counter(tuple(s.values()) for s, _ in sequences)
    # np.array_split(range(1000), 192): the first 40 states get 6 chains, the other 152 get 5.
    assert [per_state[tuple(s.values())] for s in states] == [6] * 40 + [5] * 152
    # Shuffled: the state-major order is gone.
    firsts = [states.index(s) for s, _ in sequences[:20]]
    assert firsts != sorted(firsts)


def test_sequences_are_valid_chains(sequences):
    for state, seq in sequences:
        assert len(seq) == 5 == len(set(seq))
        assert len({chains.TASK_CATEGORIES[t] for t in seq}) == 5
        assert chains.is_valid_sequence(state, seq)
        s = state
        for task in seq:
            s = chains.apply_task(s, task)  # exactly one matching rule at each step
    assert chains.is_valid_sequence(sequences[0][0], sequences[0][1])
    # Every task is drawn somewhere, except those no chain can start with are never first.
    assert {t for _, seq in sequences for t in seq} == set(chains.CALVIN_TASK_ORDER)
    first = {seq[0] for _, seq in sequences}
    assert not first & {"place_in_slider", "place_in_drawer", "stack_block", "unstack_block"}


def test_sequences_match_calvins_get_sequences(sequences):
    assert digest(sequences) == CALVIN_SHA256[1000]
    # Fewer chains than states: most states get none; the draws per state are unchanged.
    small = chains.sample_sequences(50)
    assert digest(small) == CALVIN_SHA256[50]
    assert chains.sample_sequences(50) == small
    # Each entry owns its state dict.
    small[0][0]["led"] = 7
    assert all(s["led"] in (0, 1) for s, _ in small[1:])


def test_draws_are_legacy_choice_without_replacement():
    for seed in (0, 5, 191):
        reference = np.random.RandomState(seed)
        drawn = chains._draws(np.random.RandomState(seed), 300)
        for row in drawn:
            expected = reference.choice(np.array(chains.CALVIN_TASK_ORDER), size=5, replace=False)
            assert [chains.CALVIN_TASK_ORDER[i] for i in row] == expected.tolist()


# Physical starts.


def test_the_neutral_robot_obs_is_the_envs_rest_pose():
    env = nlgoals_rs.TabletopEnv()
    neutral = chains.NEUTRAL_ROBOT_OBS
    assert neutral.shape == (15,) and neutral[6] == 0.08 and neutral[14] == 1.0
    # The arm is set there, then reset's physics step lets the position motors take its weight
    # (a few 1e-5 rad, as PyBullet's arm after its reset).
    for obs in [env.observation()] + [env.reset(seed=s) for s in (0, 1, 17, 12345)]:
        r = obs["robot_obs"]
        np.testing.assert_allclose(r[:6], neutral[:6], atol=1e-4)
        np.testing.assert_allclose(r[7:], neutral[7:], atol=1e-4)
        assert abs(r[6] - 0.08) < 1e-4  # the fingers' width after one physics step
    # Resetting to it from elsewhere gives the same pose.
    env.step(np.array([1.0, 1.0, -1.0, 0.5, 0.0, 0.0, -1.0]))
    r = env.reset_to_state(neutral, env.observation()["scene_obs"])["robot_obs"]
    np.testing.assert_allclose(r[:6], neutral[:6], atol=1e-4)


def test_chains_start_from_calvins_literal_robot_state_within_1e5_of_the_rest_pose():
    # CALVIN's get_env_state_for_initial_condition resets every chain to its 8-digit literal; it is
    # the rest pose as CALVIN recorded it (our q0 FK), rounded.
    calvin, neutral = chains.CALVIN_START_ROBOT_OBS, chains.NEUTRAL_ROBOT_OBS
    assert calvin[14] == 1.0 and not np.array_equal(calvin, neutral)
    np.testing.assert_allclose(calvin, neutral, atol=1e-5)


def test_physical_starts_follow_the_symbolic_state():
    table_orders = set()
    for state in chains.symbolic_start_states():
        robot, scene = chains.physical_start(state)
        assert robot.shape == (15,) and scene.shape == (24,)
        np.testing.assert_array_equal(robot, chains.CALVIN_START_ROBOT_OBS)
        again = chains.physical_start(dict(reversed(state.items())))
        np.testing.assert_array_equal(again[1], scene)
        assert scene[0] == (0.28 if state["slider"] == "left" else 0.0)
        assert scene[1] == (0.22 if state["drawer"] == "open" else 0.0)
        assert scene[2] == 0.0 and scene[3] == (0.088 if state["lightbulb"] else 0.0)
        assert (scene[4], scene[5]) == (state["lightbulb"], state["led"])
        spots = []
        for b in chains.BLOCKS:
            k = chains.BLOCK_OFFSET[b]
            pos, (roll, pitch, yaw) = scene[k : k + 3], scene[k + 3 : k + 6]
            assert roll == pitch == 0.0 and np.pi / 2 - np.pi / 8 <= yaw <= np.pi / 2 + np.pi / 8
            place = state[f"{b}_block"]
            if place == "table":
                assert any(np.allclose(pos, p, atol=2e-5) for p in [(0.05, -0.12, 0.46), (0.23, -0.12, 0.46)])
                spots.append(round(pos[0], 2))
            else:
                np.testing.assert_allclose(pos, chains.SLIDER_SPOTS[place])
        assert len(spots) == len(set(spots))  # never two blocks on one spot
        if state["red_block"] == "table":
            table_orders.add(round(scene[6], 2))
    # The per-state shuffle puts red on either table spot.
    assert table_orders == {0.05, 0.23}
    scenes = [chains.physical_start(s)[1].tolist() for s in chains.symbolic_start_states()]
    assert hashlib.sha256(json.dumps(scenes).encode()).hexdigest() == CALVIN_SCENE_OBS_SHA256
    with pytest.raises(ValueError, match="drawer"):
        chains.physical_start({**chains.symbolic_start_states()[0], "blue_block": "drawer"})


def test_physical_starts_rest_where_placed_in_the_env():
    env = nlgoals_rs.TabletopEnv()
    worst = 0.0
    for state in chains.symbolic_start_states():
        robot, scene = chains.physical_start(state)
        env.reset_to_state(robot, scene)
        for _ in range(15):
            obs = env.step(STILL)
        now = obs["scene_obs"]
        assert abs(now[0] - scene[0]) < 0.01 and abs(now[1] - scene[1]) < 0.01, state
        assert abs(now[3] - scene[3]) < 0.005 and now[2] < 0.01, state  # switch held, button not pressed
        assert (now[4], now[5]) == (scene[4], scene[5]), state
        for b in chains.BLOCKS:
            k = chains.BLOCK_OFFSET[b]
            moved = np.linalg.norm(now[k : k + 3] - scene[k : k + 3])
            worst = max(worst, moved)
            assert moved < 0.01 and abs(now[k + 2] - 0.46) < 0.005, (state, b, now[k : k + 6])
            assert abs(now[k + 3]) < 0.05 and abs(now[k + 4]) < 0.05, (state, b)  # upright
            x, y = now[k], now[k + 1]
            place = state[f"{b}_block"]
            # On the work surface in front of the cabinet, or inside the named compartment.
            assert (y < 0.0) if place == "table" else (0.02 < y < 0.16), (state, b)
            if place != "table":
                assert (x < -0.105) == (place == "slider_left"), (state, b)
    print(f"worst block displacement after 15 still steps: {worst * 1000:.1f} mm")


def run_expert(env: nlgoals_rs.TabletopEnv, state: dict, task: str) -> str:
    """'ok', 'failed' or 'refused': the expert on ``task`` from ``state``'s physical start, judged by the oracle."""
    env.reset_to_state(*chains.physical_start(state))
    start = env.snapshot()
    try:
        for _ in range(EP_LEN):
            action = env.expert_action(task)
            env.step(STILL if action is None else action)
            if task in env.completed_tasks(start):
                return "ok"
    except ValueError:  # the expert's own precondition (e.g. no room to push)
        return "refused"
    return "failed"


def expert_on_first_tasks(sequences, n: int) -> collections.Counter:
    """Run the expert on the first tasks of the first ``n`` chains; assert that at least 95% are solved."""
    env = nlgoals_rs.TabletopEnv()
    tally = collections.Counter()
    for state, seq in sequences[:n]:
        tally[run_expert(env, state, seq[0]), seq[0].split("_")[0]] += 1
    ok = sum(v for (r, _), v in tally.items() if r == "ok")
    refused = sum(v for (r, _), v in tally.items() if r == "refused")
    print(f"expert solves {ok}/{n} first tasks, {refused} refused; by (result, verb): {dict(tally)}")
    # CALVIN's fixed table spots are within the push expert's reach (it was not, before: 113 of
    # the 1000 were pushes it refused), so nothing is refused and at most 5% fail.
    assert ok >= 0.95 * n, f"{ok} of {n} first tasks solved"
    assert refused == 0
    return tally


def test_the_expert_solves_the_first_tasks_from_physical_starts(sequences):
    expert_on_first_tasks(sequences, 100)


@pytest.mark.slow
def test_the_expert_solves_all_1000_first_tasks(sequences):
    expert_on_first_tasks(sequences, 1000)  # at least 950


def test_blocks_in_the_open_compartment_can_be_lifted():
    # The oracle's lift_*_slider needs the block touching the cabinet floor at the start.
    env = nlgoals_rs.TabletopEnv()
    results = collections.Counter()
    for state, b in itertools.product(chains.symbolic_start_states(), chains.BLOCKS):
        task = f"lift_{b}_block_slider"
        if chains.successors(state, task):
            results[run_expert(env, state, task), state[f"{b}_block"]] += 1
    print(f"lift from the open compartment: {dict(results)}")
    # Each block lies in the uncovered compartment in 24 of the 192 states, 12 per side.
    assert results.total() == 144
    assert sum(v for (r, _), v in results.items() if r == "ok") >= 0.9 * 144
