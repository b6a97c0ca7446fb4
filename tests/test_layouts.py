"""Differential tests: the same world built in Minigrid and in nlgoals_rs must observe, render
and step identically. 10,000 random layouts x 200 random actions."""

from __future__ import annotations

import random

import numpy as np
import pytest

from layouts import carried_triple, make_minigrid, make_ours, minigrid_full_encoding, random_layout

NUM_LAYOUTS = 10_000
BATCH = 100
STEPS = 200
TILE_SIZES = [8, 8, 16, 28, 32, 5, 7, 11, 13]


def compare_state(mg, ours, seed, tile_size, highlight, where):
    ctx = f"layout seed {seed}, {where}, tile {tile_size}, highlight {highlight}"
    obs = mg.gen_obs()
    o = ours.observation()
    np.testing.assert_array_equal(o["image"], obs["image"], err_msg=f"obs image: {ctx}")
    assert o["direction"] == obs["direction"], ctx
    assert o["mission"] == obs["mission"], ctx
    np.testing.assert_array_equal(ours.full_encoding(), minigrid_full_encoding(mg), err_msg=f"full encoding: {ctx}")
    np.testing.assert_array_equal(ours.visibility(), mg.gen_obs_grid()[1], err_msg=f"visibility mask: {ctx}")
    np.testing.assert_array_equal(
        ours.render(tile_size, highlight), mg.get_frame(highlight, tile_size), err_msg=f"full render: {ctx}"
    )
    np.testing.assert_array_equal(
        ours.render_agent_view(tile_size),
        mg.get_frame(tile_size=tile_size, agent_pov=True),
        err_msg=f"agent-view render: {ctx}",
    )


@pytest.mark.parametrize("batch", range(NUM_LAYOUTS // BATCH))
def test_layouts_observe_render_and_step_identically(batch):
    for seed in range(batch * BATCH, (batch + 1) * BATCH):
        layout = random_layout(seed)
        mg, ours = make_minigrid(layout), make_ours(layout)
        rng = random.Random(10**6 + seed)
        tile_size, highlight = rng.choice(TILE_SIZES), rng.random() < 0.5
        compare_state(mg, ours, seed, tile_size, highlight, "initial state")
        for t in range(STEPS):
            a = rng.randrange(7)
            obs, rew, term, trunc, _ = mg.step(a)
            o, r, te, tr, _ = ours.step(a)
            ctx = f"layout seed {seed}, step {t}, action {a}"
            np.testing.assert_array_equal(o["image"], obs["image"], err_msg=ctx)
            assert (o["direction"], r, te, tr) == (obs["direction"], rew, term, trunc), ctx
            assert ours.carrying == carried_triple(mg), ctx
            assert ours.agent_pos == tuple(int(v) for v in mg.agent_pos), ctx
        np.testing.assert_array_equal(ours.grid_encoding(), mg.grid.encode(), err_msg=f"layout seed {seed}: final grid")
        compare_state(mg, ours, seed, tile_size, not highlight, "after the rollout")
