"""Seed-for-seed identity of every BabyAI level with Minigrid: the generated world after
`reset(seed)`, and lock-step rollouts of random actions."""

from __future__ import annotations

import contextlib
import io
import random

import gymnasium as gym
import minigrid  # noqa: F401  (registers the BabyAI ids)
import numpy as np
import pytest

import nlgoals_rs

LEVELS = nlgoals_rs.level_ids("minigrid")
SEEDS = range(1000)
SLOW_SEEDS = range(1000, 5000)
ROLLOUT_SEEDS = range(5)


def minigrid_env(level_id):
    return gym.make(level_id).unwrapped


def quiet_reset(env, seed):
    # Minigrid prints a line for every rejected generation attempt.
    with contextlib.redirect_stdout(io.StringIO()):
        return env.reset(seed=seed)


def carried(env):
    return None if env.carrying is None else tuple(int(v) for v in env.carrying.encode())


def assert_same_level(ours, mg, ctx):
    assert ours.mission == mg.mission, ctx
    np.testing.assert_array_equal(ours.grid_encoding(), mg.grid.encode(), err_msg=ctx)
    assert ours.agent_pos == tuple(int(v) for v in mg.agent_pos), ctx
    assert ours.agent_dir == mg.agent_dir, ctx
    assert ours.carrying == carried(mg), ctx
    assert ours.max_steps == mg.max_steps, ctx


def test_all_96_levels_are_registered():
    reference = sorted(s.id for s in gym.registry.values() if s.id.startswith("BabyAI-"))
    assert len(reference) == 96
    assert sorted(LEVELS) == reference


def check_seeds(level_id, seeds):
    mg, ours = minigrid_env(level_id), nlgoals_rs.make(level_id, seed=0)
    for seed in seeds:
        quiet_reset(mg, seed)
        ours.reset(seed=seed)
        assert_same_level(ours, mg, f"{level_id} seed {seed}")


@pytest.mark.parametrize("level_id", LEVELS)
def test_reset_matches_minigrid(level_id):
    check_seeds(level_id, SEEDS)


@pytest.mark.slow
@pytest.mark.parametrize("level_id", LEVELS)
def test_reset_matches_minigrid_long_sweep(level_id):
    check_seeds(level_id, SLOW_SEEDS)


@pytest.mark.parametrize("level_id", LEVELS)
def test_unseeded_resets_continue_the_stream_like_minigrid(level_id):
    mg, ours = minigrid_env(level_id), nlgoals_rs.make(level_id)
    quiet_reset(mg, 123)
    ours.reset(seed=123)
    for k in range(5):
        with contextlib.redirect_stdout(io.StringIO()):
            mg.reset()
        ours.reset()
        assert_same_level(ours, mg, f"{level_id} unseeded reset {k}")


@pytest.mark.parametrize("level_id", LEVELS)
def test_lockstep_rollouts_match_minigrid(level_id):
    mg, ours = minigrid_env(level_id), nlgoals_rs.make(level_id, seed=0)
    for seed in ROLLOUT_SEEDS:
        obs_mg, _ = quiet_reset(mg, seed)
        obs, _ = ours.reset(seed=seed)
        np.testing.assert_array_equal(obs["image"], obs_mg["image"])
        rng = random.Random(seed)
        for t in range(min(mg.max_steps, 400)):
            a = rng.randrange(7)
            o_mg, r_mg, te_mg, tr_mg, _ = mg.step(a)
            o, r, te, tr, _ = ours.step(a)
            ctx = f"{level_id} seed {seed} step {t} action {a}"
            np.testing.assert_array_equal(o["image"], o_mg["image"], err_msg=ctx)
            assert (o["direction"], o["mission"], r, te, tr) == (
                o_mg["direction"],
                o_mg["mission"],
                r_mg,
                te_mg,
                tr_mg,
            ), ctx
            assert ours.carrying == carried(mg), ctx
            if te or tr:
                break


def test_unknown_level_is_named():
    with pytest.raises(ValueError, match="BabyAI-Nope-v0"):
        nlgoals_rs.make("BabyAI-Nope-v0")


def test_explicit_state_env_has_no_level_to_reset():
    enc = np.zeros((5, 5, 3), np.uint8)
    enc[..., 0] = 1
    env = nlgoals_rs.GridEnv.from_encoding(enc, (1, 1), 0)
    with pytest.raises(ValueError, match="no level"):
        env.reset(seed=0)
