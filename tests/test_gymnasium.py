"""Gymnasium registration, spaces and API, Minigrid's reusable env tests against our ids, pickling,
and `VecEnv` against gymnasium's `SyncVectorEnv` over Minigrid."""

from __future__ import annotations

import contextlib
import io
import pickle
import random

import gymnasium as gym
import minigrid  # noqa: F401
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import nlgoals_rs

OUR_IDS = [f"nlgoals/{i}" for i in nlgoals_rs.level_ids()]
SAMPLE = [f"nlgoals/{i}" for i in ["BabyAI-GoToLocal-v0", "BabyAI-BossLevel-v0", "BabyAI-PutNextS5N2Carrying-v0",
                                   "BabyAI-KeyCorridorS3R3-v0", "Custom-GoToObjK-v0"]]  # fmt: skip


@pytest.mark.parametrize("env_id", OUR_IDS)
def test_check_env(env_id):
    env = gym.make(env_id).unwrapped
    with contextlib.redirect_stdout(io.StringIO()):
        check_env(env)


def test_spaces_match_minigrid():
    ours = gym.make("nlgoals/BabyAI-GoTo-v0")
    ref = gym.make("BabyAI-GoTo-v0")
    assert ours.action_space == ref.action_space
    for key in ("image", "direction"):
        assert ours.observation_space[key] == ref.observation_space[key]
    assert set(ours.observation_space.spaces) == set(ref.observation_space.spaces)


@pytest.mark.parametrize("env_id", SAMPLE)
def test_env_determinism_rollout(env_id):
    # Minigrid's test_env_determinism_rollout: two envs, seed 0, 50 random actions, reset on done.
    env_1, env_2 = gym.make(env_id), gym.make(env_id)
    o1, _ = env_1.reset(seed=0)
    o2, _ = env_2.reset(seed=0)
    np.testing.assert_array_equal(o1["image"], o2["image"])
    env_1.action_space.seed(0)
    for _ in range(50):
        a = env_1.action_space.sample()
        r1 = env_1.step(a)
        r2 = env_2.step(a)
        np.testing.assert_array_equal(r1[0]["image"], r2[0]["image"])
        assert r1[1:4] == r2[1:4] and r1[0]["mission"] == r2[0]["mission"]
        if r1[2] or r1[3]:
            env_1.reset(seed=0)
            env_2.reset(seed=0)


@pytest.mark.parametrize("env_id", SAMPLE)
def test_render_modes(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3


@pytest.mark.parametrize("env_id", SAMPLE)
def test_spec_json_serialization(env_id):
    spec = gym.spec(env_id)
    assert gym.envs.registration.EnvSpec.from_json(spec.to_json()) == spec


@pytest.mark.parametrize("env_id", SAMPLE)
def test_max_steps_argument(env_id):
    env = gym.make(env_id, max_steps=50)
    env.reset(seed=0)
    for step in range(1, 51):
        _, _, terminated, truncated, _ = env.step(4)  # drop: never ends an episode by itself
        if terminated:
            break
        assert truncated == (step == 50)


@pytest.mark.parametrize("env_id", SAMPLE)
def test_pickle_env(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=7)
    rng = random.Random(0)
    for _ in range(10):
        env.step(rng.randrange(7))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        a = rng.randrange(7)
        r1, r2 = env.step(a), clone.step(a)
        np.testing.assert_array_equal(r1[0]["image"], r2[0]["image"])
        assert r1[1:4] == r2[1:4]
    # The random stream survives too: the next unseeded episodes agree.
    for _ in range(3):
        assert env.reset()[0]["mission"] == clone.reset()[0]["mission"]
        np.testing.assert_array_equal(env.native.grid_encoding(), clone.native.grid_encoding())


def test_agent_sees_a_ball_it_faces():
    # Minigrid's test_agent_sees_method, ported: decode the observation and find the object.
    from minigrid.core.grid import Grid

    env = gym.make("nlgoals/BabyAI-GoToRedBallNoDists-v0").unwrapped
    for seed in range(50):
        obs, _ = env.reset(seed=seed)
        grid, _ = Grid.decode(obs["image"])
        seen = ("red", "ball") in grid
        front = env.native.grid_encoding()[
            tuple(np.add(env.agent_pos, [[1, 0], [0, 1], [-1, 0], [0, -1]][env.agent_dir]))
        ]
        if tuple(front) == (6, 0, 0):
            assert seen


def test_sync_vector_env_over_our_ids():
    envs = SyncVectorEnv([lambda: gym.make("nlgoals/BabyAI-GoToLocal-v0")] * 3)
    obs, _ = envs.reset(seed=0)
    assert obs["image"].shape == (3, 7, 7, 3)
    envs.step(envs.action_space.sample())


@pytest.mark.parametrize("level_id", ["BabyAI-GoToLocalS5N2-v0", "BabyAI-PutNextLocal-v0", "BabyAI-BossLevel-v0"])
def test_vec_env_matches_sync_vector_env_over_minigrid(level_id):
    n, steps = 4, 300
    # A short step limit makes every env end (and auto-reset) several times.
    ref = SyncVectorEnv([lambda: gym.make(level_id, max_steps=40)] * n, autoreset_mode=AutoresetMode.SAME_STEP)
    ours = nlgoals_rs.VecEnv(level_id, n, seed=11, max_steps=40)
    with contextlib.redirect_stdout(io.StringIO()):
        o_ref, _ = ref.reset(seed=11)
    o, _ = ours.reset(seed=11)
    np.testing.assert_array_equal(o["image"], o_ref["image"])
    assert list(o["mission"]) == list(o_ref["mission"])
    rng = np.random.default_rng(0)
    ended = 0
    for t in range(steps):
        a = rng.integers(0, 7, size=n)
        with contextlib.redirect_stdout(io.StringIO()):
            o_ref, r_ref, te_ref, tr_ref, info_ref = ref.step(a)
        o, r, te, tr, info = ours.step(a.astype(np.int64))
        ctx = f"{level_id} step {t}"
        np.testing.assert_array_equal(o["image"], o_ref["image"], err_msg=ctx)
        np.testing.assert_array_equal(o["direction"], o_ref["direction"], err_msg=ctx)
        assert list(o["mission"]) == list(o_ref["mission"]), ctx
        np.testing.assert_array_equal(r, r_ref, err_msg=ctx)
        np.testing.assert_array_equal(te, te_ref, err_msg=ctx)
        np.testing.assert_array_equal(tr, tr_ref, err_msg=ctx)
        done = te | tr
        for i in np.flatnonzero(done):
            np.testing.assert_array_equal(info["final_obs"][i], info_ref["final_obs"][i]["image"], err_msg=ctx)
        ended += int(done.sum())
    assert ended > 0, "the rollout must exercise auto-reset"


def test_vec_env_equals_single_envs_seeded_seed_plus_i():
    n = 5
    vec = nlgoals_rs.VecEnv("BabyAI-GoToObj-v0", n, seed=100)
    singles = [nlgoals_rs.make("BabyAI-GoToObj-v0", seed=100 + i) for i in range(n)]
    assert vec.missions() == [e.mission for e in singles]
    rng = np.random.default_rng(1)
    for _ in range(100):
        a = rng.integers(0, 7, size=n)
        o, r, te, tr, _ = vec.step(a)
        for i, e in enumerate(singles):
            _, ri, tei, tri, _ = e.step(int(a[i]))
            if tei or tri:
                obs_i, _ = e.reset()
            else:
                obs_i = e.observation()
            np.testing.assert_array_equal(o["image"][i], obs_i["image"])
            assert (r[i], te[i], tr[i]) == (ri, tei, tri)


def test_vec_env_without_autoreset_per_env_seeds_and_front_cells_equal_minigrid():
    # Evaluation's view of a VecEnv: arbitrary seeds, envs that stay ended, the faced cell and where.
    seeds = [7, 1_000_000_000, 3, 123_456]
    vec = nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", len(seeds), autoreset=False, max_steps=30)
    assert not vec.autoreset
    vec.reset(seeds=seeds)
    refs = [gym.make("BabyAI-GoToLocal-v0", max_steps=30).unwrapped for _ in seeds]
    for env, s in zip(refs, seeds, strict=True):
        with contextlib.redirect_stdout(io.StringIO()):
            env.reset(seed=s)
    assert vec.missions() == [e.mission for e in refs]
    rng = np.random.default_rng(5)
    ended = 0
    for _ in range(40):
        a = rng.integers(0, 7, size=len(seeds))
        o, r, te, tr, _ = vec.step(a)
        fronts, where = vec.front_cells(), vec.front_positions()
        assert where.shape == (len(seeds), 2) and where.dtype == np.int64
        for i, env in enumerate(refs):
            obs_i, ri, tei, tri, _ = env.step(int(a[i]))
            np.testing.assert_array_equal(o["image"][i], obs_i["image"])
            assert (r[i], te[i], tr[i]) == (ri, tei, tri)
            cell = env.grid.get(*env.front_pos)
            expected = cell.encode() if cell is not None else (1, 0, 0)
            assert tuple(fronts[i]) == tuple(expected)
            assert tuple(where[i]) == tuple(int(v) for v in env.front_pos)
            ended += int(tei or tri)
    assert ended > 0, "some episode must end (and stay ended)"
    with pytest.raises(ValueError, match="not both"):
        vec.reset(seed=1, seeds=seeds)
    with pytest.raises(ValueError, match="invalid seeds: has length 2"):
        vec.reset(seeds=[1, 2])


def test_vec_env_errors_name_the_env():
    vec = nlgoals_rs.VecEnv("BabyAI-GoToObj-v0", 3, seed=0)
    with pytest.raises(ValueError, match=r"env 1 \(actions\[1\]\)"):
        vec.step(np.array([0, 9, 0]))
    with pytest.raises(ValueError, match="length 2, expected num_envs = 3"):
        vec.step(np.array([0, 0]))
    with pytest.raises(ValueError, match="num_envs"):
        nlgoals_rs.VecEnv("BabyAI-GoToObj-v0", 0)


@pytest.mark.parametrize("level_id", ["BabyAI-GoToLocal-v0", "BabyAI-BossLevel-v0"])
def test_vec_env_render_equals_minigrid_frames(level_id):
    n = 6
    vec = nlgoals_rs.VecEnv(level_id, num_envs=n, seed=11)
    vec.reset(seed=11)
    refs = [gym.make(level_id).unwrapped for _ in range(n)]
    for i, env in enumerate(refs):
        with contextlib.redirect_stdout(io.StringIO()):
            env.reset(seed=11 + i)
    for _ in range(3):
        for highlight in (False, True):
            frames = vec.render(tile_size=5, highlight=highlight)
            for i, env in enumerate(refs):
                np.testing.assert_array_equal(frames[i], env.get_frame(highlight=highlight, tile_size=5))
        vec.step(np.ones(n, np.int64))  # turn right: never ends an episode
        for env in refs:
            env.step(1)
    out = np.zeros_like(frames)
    assert vec.render(tile_size=5, highlight=True, out=out) is out
    with pytest.raises(ValueError, match="out has shape"):
        vec.render(tile_size=4, out=out)
