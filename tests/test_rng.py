"""numpy-compatible randomness: our Rng against numpy's Generator(PCG64(SeedSequence(seed))) and
Minigrid's `_rand_*` helpers."""

from __future__ import annotations

import pickle
import random

import numpy as np
import pytest
from gymnasium.utils import seeding

import nlgoals_rs
from layouts import Layout, LayoutEnv

SEEDS = [
    *range(40),
    *[2**31 - 1, 2**32 - 1, 2**32, 2**32 + 7, 2**63 + 5, 2**64 - 1, 2**64, 2**64 + 1, 2**96 + 3, 2**127 + 11],
    *[2**128, 2**160 + 99, 2**300 + 1, 123456789012345678901234567890],
]
DRAWS_PER_SEED = 20_000

# Integer ranges (low, high): size one (consumes nothing), small, around the 32-bit boundary, large,
# negative, and the whole int64 range.
RANGES = [
    (0, 1),
    (5, 6),
    (-3, -2),
    (0, 2),
    (0, 3),
    (0, 6),
    (1, 7),
    (0, 100),
    (-50, 50),
    (0, 1000003),
    (0, 2**31),
    (0, 2**32 - 1),
    (0, 2**32),
    (0, 2**32 + 1),
    (-(2**40), 2**40),
    (0, 2**62 + 12345),
    (0, 2**63 - 1),
    (-(2**63), 2**63 - 1),
    (-(2**63), 0),
    (7, 2**53),
]
FLOAT_RANGES = [(0.0, 1.0), (-1.0, 1.0), (0.0, 1e-3), (-1e300, 1e300), (3.5, 3.5), (-5.0, -4.5)]


def draw_plan(seed: int):
    """A deterministic mix of integer and float draws."""
    r = random.Random(seed)
    ops = np.zeros(DRAWS_PER_SEED, np.uint8)
    il = np.zeros(DRAWS_PER_SEED, np.int64)
    ih = np.ones(DRAWS_PER_SEED, np.int64)
    fl = np.zeros(DRAWS_PER_SEED)
    fh = np.ones(DRAWS_PER_SEED)
    for k in range(DRAWS_PER_SEED):
        if r.random() < 0.15:
            ops[k] = 1
            fl[k], fh[k] = r.choice(FLOAT_RANGES)
        elif r.random() < 0.3:
            lo = r.randrange(-1000, 1000)
            il[k], ih[k] = lo, lo + r.randrange(1, 5000)
        else:
            il[k], ih[k] = r.choice(RANGES)
    return ops, il, ih, fl, fh


@pytest.mark.parametrize("seed", SEEDS)
def test_mixed_draws_match_numpy(seed):
    ops, il, ih, fl, fh = draw_plan(seed % 2**32 + len(str(seed)))
    ref = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))
    ints, floats = nlgoals_rs.Rng(seed).mixed(ops, il, ih, fl, fh)
    for k in range(DRAWS_PER_SEED):
        if ops[k] == 0:
            expect = int(ref.integers(int(il[k]), int(ih[k])))
            assert ints[k] == expect, f"seed {seed} draw {k}: integers({il[k]}, {ih[k]})"
        else:
            expect = float(ref.uniform(fl[k], fh[k]))
            assert floats[k] == expect, f"seed {seed} draw {k}: uniform({fl[k]}, {fh[k]})"


def test_total_draws_is_at_least_a_million():
    assert len(SEEDS) >= 50 and len(SEEDS) * DRAWS_PER_SEED >= 1_000_000


def test_gymnasium_seeding_is_what_we_emulate():
    for seed in [0, 1, 2**40, 2**70]:
        g, _ = seeding.np_random(seed)
        ours = nlgoals_rs.Rng(seed)
        assert [int(g.integers(0, 1000)) for _ in range(100)] == [ours.integers(0, 1000) for _ in range(100)]


def test_scalar_methods_and_buffered_halves_interleave_like_numpy():
    ref = np.random.Generator(np.random.PCG64(np.random.SeedSequence(2024)))
    ours = nlgoals_rs.Rng(2024)
    for k in range(5000):
        if k % 3 == 0:
            assert ours.uniform(-2.0, 5.0) == ref.uniform(-2.0, 5.0)
        elif k % 3 == 1:
            assert ours.integers(0, 17) == ref.integers(0, 17)
        else:
            assert ours.integers(0, 2**40) == ref.integers(0, 2**40)


@pytest.mark.parametrize("seed", [0, 7, 2**33, 2**65])
def test_minigrid_helpers_match(seed):
    env = LayoutEnv(Layout(5, 5, {}, (1, 1), 0))
    env.reset(seed=seed)
    ours = nlgoals_rs.Rng(seed)
    colors = ["red", "green", "blue"]
    for k in range(2000):
        which = k % 7
        if which == 0:
            assert ours.integers(2, 9) == env._rand_int(2, 9)
        elif which == 1:
            assert ours.rand_bool() == env._rand_bool()
        elif which == 2:
            assert ours.rand_elem(colors) == env._rand_elem(colors)
        elif which == 3:
            pool = ["a", "b", "a", "c", "b", "d"]
            assert ours.rand_subset(pool, 4) == env._rand_subset(pool, 4)
        elif which == 4:
            assert ours.rand_color() == env._rand_color()
        elif which == 5:
            assert ours.rand_pos(1, 7, 2, 5) == tuple(env._rand_pos(1, 7, 2, 5))
        else:
            assert ours.uniform(0.0, 1.0) == env._rand_float(0.0, 1.0)


def test_state_round_trip_and_pickle():
    r = nlgoals_rs.Rng(99)
    r.integers(0, 10)  # leaves a buffered 32-bit half
    state = r.get_state()
    assert state[2] is not None
    clone = pickle.loads(pickle.dumps(r))
    twin = nlgoals_rs.Rng(0)
    twin.set_state(state)
    a = [r.integers(0, 1000) for _ in range(50)]
    assert a == [clone.integers(0, 1000) for _ in range(50)]
    assert a == [twin.integers(0, 1000) for _ in range(50)]


@pytest.mark.parametrize("bad", [-1, 1.5, "3", None, True])
def test_bad_seed_is_rejected_with_its_value(bad):
    with pytest.raises((TypeError, ValueError), match="seed"):
        nlgoals_rs.Rng(bad)


def test_bad_range_is_rejected():
    with pytest.raises(ValueError, match="low=5 high=5"):
        nlgoals_rs.Rng(0).integers(5, 5)
    with pytest.raises(ValueError, match="low=1 high=0"):
        nlgoals_rs.Rng(0).uniform(1.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        nlgoals_rs.Rng(0).uniform(-1e308, 1e308)
    ops = np.array([0, 2], np.uint8)
    z = np.zeros(2, np.int64)
    with pytest.raises(ValueError, match="draw 0"):
        nlgoals_rs.Rng(0).mixed(ops, z, z, np.zeros(2), np.ones(2))
