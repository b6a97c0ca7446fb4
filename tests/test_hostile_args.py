"""Every public function and method of the binding, driven with hostile arguments (Hypothesis).

The contract: bad input raises an ``Exception`` that says what is wrong (``ValueError``,
``TypeError``, ``OverflowError``, ``IndexError``, ``KeyError``, the module's ``DatasetError`` or
``BotError``) and never a ``pyo3_runtime.PanicException``, which derives from ``BaseException`` and so
slips past ``except Exception``. Each argument is drawn from values that break Rust-side
assumptions: negative and huge ints, NumPy scalars, bools, NaN and huge floats, arrays of the wrong
dtype, shape or writeability, nested garbage. Good values are drawn too, so that later arguments
are reached.
"""

from __future__ import annotations

import inspect
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import nlgoals_rs
from nlgoals_rs import _native

ACCEPTED = (ValueError, TypeError, OverflowError, IndexError, KeyError, nlgoals_rs.BotError)

HOSTILE_INTS = [-1, 0, 1, 2, 3, 7, -(2**31), 2**31, 2**63, 2**64, 2**70, -(2**70), 2**128, 2**200]
NUMPY_INTS = [np.int64(2), np.int32(-1), np.uint8(255), np.uint64(2**64 - 1), np.int8(3)]
HOSTILE_FLOATS = [math.nan, math.inf, -math.inf, 1e30, -1e308, 0.5, -0.0]


def _array(shape, dtype, writeable=True):
    a = np.zeros(shape, dtype)
    a.flags.writeable = writeable
    return a


HOSTILE_ARRAYS = [
    _array((3,), np.int64),
    _array((3,), np.int64, writeable=False),
    _array((0,), np.int64),
    _array((3,), np.int32),
    _array((7,), np.float64),
    _array((2, 7), np.float64),
    _array((2, 15), np.float64),
    _array((2, 24), np.float64),
    _array((15,), np.float64),
    _array((24,), np.float64),
    np.full((7,), 1e30),
    np.full((24,), 1e30),
    np.full((15,), np.nan),
    _array((1, 7, 7, 3), np.uint8),
    _array((1, 7, 7, 3), np.uint8, writeable=False),
    _array((5, 5, 3), np.uint8),
    np.full((5, 5, 3), 255, np.uint8),
    _array((2, 3), np.uint8),
    np.zeros((4, 4), np.float64)[:, ::2],  # not contiguous
    np.array([-1, 99, 2**40], np.int64),
]

MISC = [None, "", "x", "BabyAI-GoToLocal-v0", "rgb_static", "relative", "absolute", "all", "train",
        [], [1, 2], [("key", "red")], [("key", "nope")], (1, 2), (1, 2, 3), (-1, 2**70, None),
        {(1, 1): (5, 0, 0)}, {"a": 1}, b"\x00", object()]  # fmt: skip

hostile = st.one_of(
    st.sampled_from(HOSTILE_INTS),
    st.sampled_from(NUMPY_INTS),
    st.sampled_from([True, False]),
    st.sampled_from(HOSTILE_FLOATS),
    st.sampled_from(HOSTILE_ARRAYS),
    st.sampled_from(MISC),
    st.lists(st.sampled_from(HOSTILE_INTS + NUMPY_INTS), max_size=4),
)


def call_hostile(f, params: list[str], data) -> None:
    """Call `f` with a hostile draw for each of `params` (some left out); only accepted errors pass."""
    kwargs = {}
    for name in params:
        if data.draw(st.booleans(), label=f"give {name}"):
            kwargs[name] = data.draw(hostile, label=name)
    try:
        f(**kwargs)
    except ACCEPTED:
        pass
    except BaseException as e:  # a PanicException lands here
        what = f"{getattr(f, '__qualname__', f)}(**{kwargs!r})"
        pytest.fail(f"{what} raised {type(e).__module__}.{type(e).__name__}: {e}")


def params_of(f) -> list[str]:
    """The parameter names of a binding callable, from its text signature."""
    return [p for p in inspect.signature(f).parameters if p not in ("self", "$self", "cls")]


FUNCTIONS = {
    "make": nlgoals_rs.make,
    "solve_seeds": nlgoals_rs.solve_seeds,
    "level_ids": nlgoals_rs.level_ids,
    "level_goal": nlgoals_rs.level_goal,
    "level_naming": nlgoals_rs.level_naming,
    "Confound": nlgoals_rs.Confound,
    "GoalJudge": nlgoals_rs.GoalJudge,
    "render_tile": nlgoals_rs.render_tile,
    "tabletop_instructions": nlgoals_rs.tabletop_instructions,
    "part_shards": nlgoals_rs.part_shards,
    "parse_gen_args": nlgoals_rs.parse_gen_args,
    "Rng": nlgoals_rs.Rng,
    "VecEnv": nlgoals_rs.VecEnv,
    "TabletopEnv": nlgoals_rs.TabletopEnv,
    "TabletopVecEnv": nlgoals_rs.TabletopVecEnv,
    "GridEnv.from_encoding": nlgoals_rs.GridEnv.from_encoding,
}

# 150 draws per callable in the suite; NLGOALS_HOSTILE_EXAMPLES=N for a long campaign (docs/reliability.md).
EXAMPLES = int(os.environ.get("NLGOALS_HOSTILE_EXAMPLES", "150"))
CHEAP = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
@CHEAP
@given(data=st.data())
def test_module_functions_refuse_hostile_arguments_without_panicking(name, data):
    f = FUNCTIONS[name]
    call_hostile(f, params_of(f), data)


def _methods(obj) -> dict[str, object]:
    """Public bound methods of a binding object that take arguments."""
    out = {}
    for n in dir(type(obj)):
        if n.startswith("_") and n not in ("__getitem__",):
            continue
        attr = getattr(type(obj), n)
        if callable(attr) and getattr(attr, "__text_signature__", None):
            out[n] = getattr(obj, n)
    return out


def _grid():
    return nlgoals_rs.make("BabyAI-BossLevelNoUnlock-v0", seed=0)


def _vec():
    return nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", 2, seed=0)


def _tabletop():
    return nlgoals_rs.TabletopEnv()


def _tabletop_vec():
    return nlgoals_rs.TabletopVecEnv(2, seed=0)


def _rng():
    return nlgoals_rs.Rng(0)


def _confound():
    return nlgoals_rs.Confound("key:red,ball:green")


def _judge():
    return nlgoals_rs.GoalJudge("Custom-GoToRedBall-v0", nlgoals_rs.Confound("red ball:bottom-right-corner"))


OBJECTS = {
    "GridEnv": _grid,
    "VecEnv": _vec,
    "TabletopEnv": _tabletop,
    "TabletopVecEnv": _tabletop_vec,
    "Rng": _rng,
    "Confound": _confound,
    "GoalJudge": _judge,
}
METHODS = [(kind, m) for kind, make in OBJECTS.items() for m in sorted(_methods(make()))]


@pytest.mark.parametrize(("kind", "method"), METHODS)
@CHEAP
@given(data=st.data())
def test_methods_refuse_hostile_arguments_without_panicking(kind, method, data):
    obj = OBJECTS[kind]()
    f = getattr(obj, method)
    call_hostile(f, params_of(f), data)


SETTERS = [("GridEnv", "rng_state"), ("GridEnv", "level_memory"), ("GridEnv", "bot_mode")]


@pytest.mark.parametrize(("kind", "attr"), SETTERS)
@CHEAP
@given(value=hostile)
def test_setters_refuse_hostile_values_without_panicking(kind, attr, value):
    obj = OBJECTS[kind]()
    try:
        setattr(obj, attr, value)
        obj.reset(seed=1)  # the value is used: a bad room would index past the grid here
    except ACCEPTED:
        pass
    except BaseException as e:
        pytest.fail(f"{kind}.{attr} = {value!r} raised {type(e).__name__}: {e}")


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> dict[str, object]:
    root = tmp_path_factory.mktemp("hostile")
    babyai, play = root / "babyai", root / "play"
    nlgoals_rs.gen_dataset_main(["--levels", "BabyAI-GoToLocal-v0", "--episodes", "6", "--val-episodes", "2",
                                 "--out", str(babyai), "--quiet"])  # fmt: skip
    nlgoals_rs.gen_dataset_main(["--preset", "tabletop-play", "--episodes", "1", "--val-episodes", "0",
                                 "--steps", "40", "--cameras", "rgb_static,depth_static", "--out", str(play),
                                 "--quiet"])  # fmt: skip
    return {"Dataset": nlgoals_rs.Dataset(babyai), "TabletopDataset": nlgoals_rs.TabletopDataset(play)}


@pytest.mark.parametrize("kind", ["Dataset", "TabletopDataset"])
@CHEAP
@given(data=st.data())
def test_dataset_methods_refuse_hostile_arguments_without_panicking(datasets, kind, data):
    ds = datasets[kind]
    methods = _methods(ds)
    name = data.draw(st.sampled_from(sorted(methods)), label="method")
    f = methods[name]
    call_hostile(f, params_of(f), data)


@CHEAP
@given(data=st.data())
def test_dataset_paths_refuse_hostile_values_without_panicking(tmp_path_factory, data):
    junk = tmp_path_factory.mktemp("junk")
    (junk / "manifest.json").write_text(data.draw(st.sampled_from(["{}", "[]", "null", '{"splits": {}}', "\x00"])))
    (junk / "a.mcap").write_bytes(data.draw(st.binary(max_size=64)))
    path = data.draw(st.sampled_from([junk, junk / "a.mcap", junk / "missing", Path("/"), "", 3, None]))
    for cls in (nlgoals_rs.Dataset, nlgoals_rs.TabletopDataset):
        try:
            cls(path)
        except (*ACCEPTED, OSError):
            pass
        except BaseException as e:
            pytest.fail(f"{cls.__name__}({path!r}) raised {type(e).__name__}: {e}")


GEN_FLAGS = ["--episodes", "--val-episodes", "--shards", "--seed", "--steps", "--frames", "--workers",
             "--levels", "--confound", "--preset", "--cameras", "--part", "--num-parts"]  # fmt: skip
GEN_VALUES = ["-1", "0", "1", "2", "18446744073709551616", "nan", "x", "", "key:green,ball:blue,box:grey",
              "BabyAI-GoToLocal-v0", "Custom-GoToColorR-v0", "tabletop-play", "babyai-small", "rgb_static"]  # fmt: skip


@settings(max_examples=max(60, EXAMPLES // 3), deadline=None)
@given(data=st.data())
def test_gen_dataset_refuses_hostile_flags_without_panicking(tmp_path_factory, data):
    out = tmp_path_factory.mktemp("gen") / "ds"
    pairs = data.draw(st.lists(st.tuples(st.sampled_from(GEN_FLAGS), st.sampled_from(GEN_VALUES)), max_size=4))
    argv = [x for pair in pairs for x in pair]
    # Keep any run that does start small: few episodes, short play.
    argv = ["--episodes", "3", "--val-episodes", "1", "--steps", "40", *argv, "--out", str(out), "--quiet"]
    try:
        nlgoals_rs.gen_dataset_main(argv)
    except ACCEPTED:
        pass
    except BaseException as e:
        pytest.fail(f"gen_dataset_main({argv!r}) raised {type(e).__name__}: {e}")


def test_the_harness_fails_on_a_panic():
    """What the tests above rely on: a Rust panic reaching Python is reported, not swallowed."""

    @settings(max_examples=1, deadline=None)
    @given(data=st.data())
    def probe(data):
        call_hostile(_native._panic_for_tests, [], data)

    with pytest.raises(pytest.fail.Exception, match="PanicException"):
        probe()


def test_integer_errors_name_the_argument_and_numpy_integers_are_ints():
    with pytest.raises(ValueError, match="num_envs must be non-negative, got -1"):
        nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", num_envs=-1)
    too_many = "num_envs must be in 0..=18446744073709551615, got 2361183241434822606848"
    with pytest.raises(OverflowError, match=re.escape(too_many)):
        nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", num_envs=2**71)
    with pytest.raises(ValueError, match=re.escape("num_envs: must be in 1..=65536, got 1000000")):
        nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", num_envs=10**6)
    env = nlgoals_rs.make("BabyAI-GoToLocal-v0", seed=np.int64(3))
    assert env.mission == nlgoals_rs.make("BabyAI-GoToLocal-v0", seed=3).mission
    with pytest.raises(OverflowError, match=re.escape("action must be in -9223372036854775808..=9223372036854775807")):
        env.step(2**70)
    with pytest.raises(TypeError, match="argument 'action': expected an int, got True"):
        env.step(True)
    env.step(np.int64(2))
    env.step(np.uint8(1))
    with pytest.raises(ValueError, match="tile_size must be non-negative, got -1"):
        env.render(tile_size=np.int64(-1))
    with pytest.raises(ValueError, match="agent_view_size must be non-negative"):
        nlgoals_rs.make("BabyAI-GoToLocal-v0", agent_view_size=-7)
    with pytest.raises(ValueError, match="rng_state\\[0\\] must be non-negative"):
        env.rng_state = (-1, 1, None)
    with pytest.raises(ValueError, match="level_memory: room \\(99, 99\\) is outside this level's 1x1 room grid"):
        env.level_memory = (99, 99)
    vec = nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", np.int32(2), seed=np.uint64(5))
    vec.reset(seeds=[np.int64(1), 2])
    with pytest.raises(ValueError, match="i must be non-negative"):
        vec.bot_error(-1)
    assert nlgoals_rs.Rng(np.int64(7)).integers(np.int8(0), np.int64(10)) == nlgoals_rs.Rng(7).integers(0, 10)
    tabletop = nlgoals_rs.TabletopVecEnv(np.int64(2), seed=np.int64(4), threads=np.uint8(1))
    assert tabletop.seeds_used == [4, 5]
    with pytest.raises(ValueError, match=re.escape("threads must be in 0..=1024, got 100000")):
        nlgoals_rs.TabletopVecEnv(1, threads=100000)


def test_arrays_in_use_or_read_only_are_errors_not_panics():
    vec = nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", 3, seed=0)
    obs, _ = vec.reset(seed=0)
    # The direction array is the VecEnv's own buffer, written by the step it drives: copied first.
    vec.step(obs["direction"])
    with pytest.raises(ValueError, match="out cannot be written: The given array is not writeable"):
        ro = np.zeros(3, np.int64)
        ro.flags.writeable = False
        vec.bot_actions(out=ro)
    obs["image"].flags.writeable = False
    with pytest.raises(ValueError, match="the obs\\['image'\\] buffer cannot be written"):
        vec.step(np.zeros(3, np.int64))
    env = nlgoals_rs.make("BabyAI-GoToLocal-v0", seed=0)
    out = np.zeros((2, 7, 7, 3), np.uint8)
    out.flags.writeable = False
    with pytest.raises(ValueError, match="obs_out cannot be written"):
        env.step_many(np.array([2, 2]), obs_out=out)
    # Minigrid's `_rand_subset` removes by identity first, as `list.remove`: NaN is found.
    assert math.isnan(nlgoals_rs.Rng(0).rand_subset([math.nan], 1)[0])
    with pytest.raises(ValueError, match="over the 8589934592-byte limit"):
        nlgoals_rs.VecEnv("BabyAI-GoToLocal-v0", 4096, seed=0).render(tile_size=1024)
