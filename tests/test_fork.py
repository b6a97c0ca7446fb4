"""Fork safety: every call that runs on a thread pool works in a forked child (a DataLoader worker)
after the parent used it, and gives the parent's result. The module forgets the parent's pools in
the child (their threads do not exist there); before, each call path handled this its own way or
not at all."""

from __future__ import annotations

import os
import pickle
import select
import signal
from collections.abc import Callable

import numpy as np

import nlgoals_rs
from nlgoals_rs import TabletopVecEnv


def in_forked_child(work: Callable[[], object]) -> object:
    """`work()` run in a forked child, its result pickled back; fails if the child hangs."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        try:
            os.write(write, pickle.dumps(work()))
        finally:
            os._exit(0)
    os.close(write)
    try:
        ready, _, _ = select.select([read], [], [], 20.0)
        assert ready, "the forked child hangs"
        with os.fdopen(read, "rb") as f:
            return pickle.loads(f.read())
    finally:
        if not ready:
            os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)


def test_tabletop_vec_env_after_fork():
    vec = TabletopVecEnv(2, seed=0, threads=2)
    action = np.tile([0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (2, 1))
    vec.step(action)
    child = in_forked_child(lambda: vec.step(action)["robot_obs"])
    np.testing.assert_array_equal(child, vec.step(action)["robot_obs"])


def test_babyai_vec_env_after_fork():
    vec = nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", 4, seed=0)
    actions = np.full(4, 2, dtype=np.int64)
    vec.step(actions)

    def work():
        obs, rewards, *_ = vec.step(actions)
        return obs["image"].copy(), rewards.copy(), vec.bot_actions().copy(), vec.render(tile_size=4).copy()

    child = in_forked_child(work)
    for c, p in zip(child, work(), strict=True):
        np.testing.assert_array_equal(c, p)


def test_solve_seeds_after_fork():
    solve = lambda: nlgoals_rs.solve_seeds("BabyAI-GoToLocal-v0", list(range(8)))[0]  # noqa: E731
    first = solve()
    np.testing.assert_array_equal(in_forked_child(solve), first)
