"""The Python surface of nlgoals_rs: shapes, batch calls, GIL release and clear errors."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import nlgoals_rs
from layouts import make_ours, random_layout
from nlgoals_rs import COLOR_TO_IDX, OBJECT_TO_IDX


def room(w=6, h=5):
    enc = np.zeros((w, h, 3), np.uint8)
    enc[:, :, 0] = OBJECT_TO_IDX["empty"]
    enc[[0, -1], :, :] = (OBJECT_TO_IDX["wall"], COLOR_TO_IDX["grey"], 0)
    enc[:, [0, -1], :] = (OBJECT_TO_IDX["wall"], COLOR_TO_IDX["grey"], 0)
    return enc


def test_shapes_and_fields():
    env = nlgoals_rs.GridEnv.from_encoding(room(), (1, 1), 0, mission="go", max_steps=9)
    obs = env.observation()
    assert obs["image"].shape == (7, 7, 3) and obs["image"].dtype == np.uint8
    assert obs["direction"] == 0 and obs["mission"] == "go"
    assert env.render().shape == (5 * 32, 6 * 32, 3)
    assert env.render(tile_size=28, highlight=False).shape == (140, 168, 3)
    assert env.render_agent_view(8).shape == (56, 56, 3)
    assert env.full_encoding().shape == (6, 5, 3) and tuple(env.full_encoding()[1, 1]) == (10, 0, 0)
    assert (env.width, env.height, env.max_steps, env.agent_view_size) == (6, 5, 9, 7)
    assert env.carrying is None and env.step_count == 0


def test_step_many_equals_step_by_step():
    layout = random_layout(7)
    a, b = make_ours(layout), make_ours(layout)
    actions = np.random.default_rng(0).integers(0, 7, size=300)
    v = layout.agent_view_size
    buf = np.zeros((300, v, v, 3), np.uint8)
    rew, term, trunc = a.step_many(actions, buf)
    for k, act in enumerate(actions):
        obs, r, te, tr, _ = b.step(int(act))
        np.testing.assert_array_equal(buf[k], obs["image"])
        assert (rew[k], term[k], trunc[k]) == (r, te, tr)
    assert a.agent_pos == b.agent_pos and a.step_count == b.step_count == 300


def test_render_many_equals_render():
    env = make_ours(random_layout(3))
    out = np.zeros((3, env.height * 8, env.width * 8, 3), np.uint8)
    env.render_many(out, tile_size=8, highlight=True)
    for frame in out:
        np.testing.assert_array_equal(frame, env.render(8, True))


def test_box_contents_and_door_flags():
    enc = room()
    enc[2, 1] = (OBJECT_TO_IDX["box"], COLOR_TO_IDX["red"], 0)
    enc[3, 3] = (OBJECT_TO_IDX["door"], COLOR_TO_IDX["blue"], 0)
    key = (OBJECT_TO_IDX["key"], COLOR_TO_IDX["blue"], 0)
    env = nlgoals_rs.GridEnv.from_encoding(enc, (1, 1), 0, contents={(2, 1): key}, door_flags={(3, 3): (True, True)})
    assert env.box_contents(2, 1) == key
    env.step(5)  # toggling the box reveals the key
    assert tuple(env.grid_encoding()[2, 1]) == key


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"encoding": np.zeros((5, 5), np.uint8)}, "shape"),
        ({"agent_pos": (0, 0)}, "agent_pos"),
        ({"agent_pos": (40, 1)}, "agent_pos"),
        ({"agent_dir": 4}, "agent_dir"),
        ({"agent_view_size": 4}, "agent_view_size"),
        ({"max_steps": 0}, "max_steps"),
        ({"carrying": (OBJECT_TO_IDX["wall"], 5, 0)}, "carrying"),
        ({"carrying": (OBJECT_TO_IDX["key"], 9, 0)}, "carrying"),
        ({"contents": {(2, 2): (5, 0, 0)}}, r"contents at \(2, 2\)"),
        ({"door_flags": {(2, 2): (True, False)}}, "door_flags"),
        ({"carrying_contents": (5, 0, 0)}, "carrying_contents"),
    ],
)
def test_bad_state_names_the_argument(kwargs, message):
    args = {"encoding": room(), "agent_pos": (1, 1), "agent_dir": 0, **kwargs}
    with pytest.raises(ValueError, match=message):
        nlgoals_rs.GridEnv.from_encoding(**args)


def test_wrong_dtype_is_a_clear_type_error():
    with pytest.raises(TypeError, match=r"encoding must be a uint8 numpy array.*int64"):
        nlgoals_rs.GridEnv.from_encoding(room().astype(np.int64), (1, 1), 0)


def test_bad_cell_names_its_position():
    enc = room()
    enc[3, 2] = (OBJECT_TO_IDX["key"], 0, 2)
    with pytest.raises(ValueError, match=r"cell \(3, 2\)"):
        nlgoals_rs.GridEnv.from_encoding(enc, (1, 1), 0)


def test_bad_actions_and_buffers():
    env = nlgoals_rs.GridEnv.from_encoding(room(), (1, 1), 0)
    with pytest.raises(ValueError, match="unknown action: 7"):
        env.step(7)
    with pytest.raises(ValueError, match=r"actions\[2\]"):
        env.step_many(np.array([0, 1, -1, 2], np.int64))
    with pytest.raises(ValueError, match="obs_out must have shape"):
        env.step_many(np.zeros(4, np.int64), np.zeros((3, 7, 7, 3), np.uint8))
    with pytest.raises(ValueError, match="tile_size"):
        env.render(tile_size=0)
    with pytest.raises(ValueError, match="out must have shape"):
        env.render_many(np.zeros((2, 5, 5, 3), np.uint8))


def test_unwalled_edge_raises_instead_of_crashing():
    enc = np.zeros((4, 4, 3), np.uint8)
    enc[:, :, 0] = OBJECT_TO_IDX["empty"]
    env = nlgoals_rs.GridEnv.from_encoding(enc, (3, 1), 0)
    with pytest.raises(ValueError, match="outside the grid"):
        env.step(2)


def test_batch_calls_release_the_gil():
    env = make_ours(random_layout(11))
    actions = np.random.default_rng(1).integers(0, 7, size=3_000_000)
    done = threading.Event()

    def work():
        env.step_many(actions)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    spins = 0
    while not done.is_set():
        spins += 1
    t.join()
    # With the GIL held for the whole call the main thread could not run at all meanwhile.
    assert spins > 1000


def test_a_rust_panic_is_a_python_exception():
    from nlgoals_rs import _native

    with pytest.raises(BaseException, match="deliberate panic") as info:
        _native._panic_for_tests()
    assert type(info.value).__name__ == "PanicException"
    # The interpreter is still alive and the module still works.
    assert nlgoals_rs.Rng(0).integers(0, 6) == 5


def test_oversized_frames_are_refused_not_aborted():
    enc = room(30, 30)  # 30 cells x 1024 px x 30 x 1024 x 3 bytes > 2 GiB
    env = nlgoals_rs.GridEnv.from_encoding(enc, (1, 1), 0, agent_view_size=63)
    with pytest.raises(ValueError, match="byte limit"):
        env.render(tile_size=1024)
    with pytest.raises(ValueError, match="byte limit"):
        env.render_agent_view(tile_size=1024)
    with pytest.raises(ValueError, match="agent_view_size"):
        nlgoals_rs.GridEnv.from_encoding(enc, (1, 1), 0, agent_view_size=65)
