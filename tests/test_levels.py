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


class MinigridHangError(Exception):
    pass


def reset_or_hang(env, seed, seconds=20):
    """Minigrid's reset, or MinigridHangError if it does not return (it loops forever on a few seeds,
    e.g. SynthS5R2 1741, when every free cell of the agent's room faces an object)."""
    import signal

    def on_alarm(signum, frame):
        raise MinigridHangError

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        quiet_reset(env, seed)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def check_seeds(level_id, seeds):
    mg, ours = minigrid_env(level_id), nlgoals_rs.make(level_id, seed=0)
    for seed in seeds:
        try:
            reset_or_hang(mg, seed)
        except MinigridHangError:
            ours.reset(seed=seed)  # ours gives the stuck attempt up and returns a level
            assert ours.rejections >= 1
            # The hung env is mid-generation: start both afresh (a new Minigrid env also forgets
            # LevelGen's locked_room, which persists across episodes).
            mg = minigrid_env(level_id)
            ours = nlgoals_rs.make(level_id)
            ours.level_memory = None
            continue
        ours.reset(seed=seed)
        assert_same_level(ours, mg, f"{level_id} seed {seed}")


def test_a_level_minigrid_never_finishes_generating_still_resets_here():
    env = nlgoals_rs.make("BabyAI-SynthS5R2-v0", seed=1741)
    assert env.rejections >= 1 and env.mission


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


BOT_SEEDS = range(3)


@pytest.mark.parametrize("level_id", LEVELS)
def test_lockstep_with_minigrid_bot_actions(level_id):
    """Minigrid's own bot drives Minigrid's env; ours gets the same actions. Unlike random actions
    this reaches pickups, drops next to objects, door openings and instruction sequences, so the
    verifier's verdicts are compared where they matter."""
    from minigrid.utils.baby_ai_bot import BabyAIBot

    mg, ours = minigrid_env(level_id), nlgoals_rs.make(level_id, seed=0)
    successes = 0
    for seed in BOT_SEEDS:
        quiet_reset(mg, seed)
        ours.reset(seed=seed)
        bot = BabyAIBot(mg)
        for t in range(min(mg.max_steps, 300)):
            try:
                a = bot.replan()
            except Exception:  # the bot's own failure modes (spec §7.7); the envs still agree so far
                break
            o_mg, r_mg, te_mg, tr_mg, _ = mg.step(a)
            o, r, te, tr, _ = ours.step(int(a))
            ctx = f"{level_id} seed {seed} step {t} action {int(a)}"
            np.testing.assert_array_equal(o["image"], o_mg["image"], err_msg=ctx)
            assert (r, te, tr) == (r_mg, te_mg, tr_mg), ctx
            assert ours.carrying == carried(mg), ctx
            if te or tr:
                successes += r > 0
                break
    # The bot solves most levels: the comparison covered real successes.
    if level_id not in BOT_FAILS:
        assert successes > 0, f"{level_id}: no successful episode was compared"


# Levels where Minigrid's bot does not succeed on the first seeds (spec §7.6/§7.7).
BOT_FAILS = {
    "BabyAI-GoToImpUnlock-v0",
    "BabyAI-Unlock-v0",
    "BabyAI-UnlockToUnlock-v0",
    "BabyAI-KeyInBox-v0",
    "BabyAI-PutNextS5N2Carrying-v0",
    "BabyAI-PutNextS6N3Carrying-v0",
    "BabyAI-PutNextS7N4Carrying-v0",
    "BabyAI-OpenDoorsOrderN2Debug-v0",
    "BabyAI-OpenDoorsOrderN4Debug-v0",
}


DONE_MODE_SCRIPT = r"""
import contextlib, io, random, sys
import gymnasium as gym, minigrid, numpy as np, nlgoals_rs
from minigrid.utils.baby_ai_bot import BabyAIBot
successes = 0
for level_id in sys.argv[1:]:
    mg = gym.make(level_id).unwrapped
    ours = nlgoals_rs.make(level_id, seed=0, done_actions=True)
    for seed in range(20):
        with contextlib.redirect_stdout(io.StringIO()):
            mg.reset(seed=seed)
        ours.reset(seed=seed)
        rng = random.Random(seed)
        # Even seeds: Minigrid's bot (which ends its plans with 'done'); odd seeds: random actions.
        bot = BabyAIBot(mg) if seed % 2 == 0 else None
        for t in range(min(mg.max_steps, 200)):
            if bot is not None:
                try:
                    a = int(bot.replan())
                except Exception:
                    break
            else:
                a = rng.choice([0, 1, 2, 2, 3, 4, 5, 6])
            # Minigrid's done-mode And tests `action is actions.done`: pass enum members.
            r_mg = mg.step(mg.actions(a))
            r = ours.step(a)
            assert r[1:4] == r_mg[1:4], (level_id, seed, t, a, r[1:4], r_mg[1:4])
            np.testing.assert_array_equal(r[0]["image"], r_mg[0]["image"])
            if r[2] or r[3]:
                successes += r[1] > 0
                break
assert successes > 0, "no successful done-mode episode was compared"
print("ok", successes)
"""


def test_done_action_mode_matches_minigrid_with_the_env_var():
    import os
    import subprocess
    import sys

    levels = ["BabyAI-GoToLocal-v0", "BabyAI-PickupLoc-v0", "BabyAI-PutNextLocal-v0", "BabyAI-GoToSeq-v0",
              "BabyAI-BossLevel-v0", "BabyAI-OpenTwoDoors-v0"]  # fmt: skip
    env = {**os.environ, "BABYAI_DONE_ACTIONS": "1"}
    out = subprocess.run(
        [sys.executable, "-c", DONE_MODE_SCRIPT, *levels], env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0 and out.stdout.strip().startswith("ok"), out.stderr[-3000:]
