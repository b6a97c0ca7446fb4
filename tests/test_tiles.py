"""Every tile Minigrid can draw, at several tile sizes, must equal Minigrid's `Grid.render_tile`."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from minigrid.core.grid import Grid
from minigrid.core.world_object import Ball, Box, Door, Floor, Goal, Key, Lava, Wall

import nlgoals_rs
from nlgoals_rs import COLOR_TO_IDX, OBJECT_TO_IDX

COLORS = list(COLOR_TO_IDX)


def all_objects():
    """(Minigrid object or None, our triple or None) for every drawable object."""
    yield None, None
    yield Lava(), (OBJECT_TO_IDX["lava"], 0, 0)
    for c in COLORS:
        ci = COLOR_TO_IDX[c]
        for cls, name in [(Wall, "wall"), (Floor, "floor"), (Goal, "goal"), (Key, "key"), (Ball, "ball"), (Box, "box")]:
            yield cls(c), (OBJECT_TO_IDX[name], ci, 0)
        for state, (is_open, is_locked) in enumerate([(True, False), (False, False), (False, True)]):
            yield Door(c, is_open=is_open, is_locked=is_locked), (OBJECT_TO_IDX["door"], ci, state)


# The sizes the thesis and Minigrid use, plus odd ones; more under the slow marker (Minigrid's
# per-pixel Python rasteriser makes large tiles slow to draw on its side).
SIZES = [8, 16, 28, 32, 5, 7, 13]
SLOW_SIZES = [3, 9, 24, 48, 64]


@pytest.mark.parametrize("tile_size", SIZES + [pytest.param(s, marks=pytest.mark.slow) for s in SLOW_SIZES])
def test_every_tile_matches_minigrid(tile_size):
    n = 0
    for (obj, trip), agent_dir, highlight in itertools.product(all_objects(), [None, 0, 1, 2, 3], [False, True]):
        ref = Grid.render_tile(obj, agent_dir=agent_dir, highlight=highlight, tile_size=tile_size)
        ours = nlgoals_rs.render_tile(trip, agent_dir=agent_dir, highlight=highlight, tile_size=tile_size)
        assert ours.dtype == np.uint8 and ours.shape == (tile_size, tile_size, 3)
        # Minigrid's cached tile is float64 (it truncates when pasted into the uint8 frame).
        np.testing.assert_array_equal(ours, ref.astype(np.uint8), err_msg=f"{trip} dir={agent_dir} hl={highlight}")
        n += 1
    assert n == (1 + 1 + 6 * 9) * 5 * 2
