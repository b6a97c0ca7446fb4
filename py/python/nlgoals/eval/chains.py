"""The symbolic side of CALVIN's long-horizon (LH-MTLC) chains (spec §4.4): start states, tasks, sampling.

CALVIN evaluates a policy on 1000 chains of 5 instructions. Each chain starts from one of 192
*symbolic* states (which lights are on, where the door and drawer are, where each block is), and its
tasks are drawn so that each one's symbolic precondition holds once the earlier tasks' effects are
applied. :func:`physical_start` turns a symbolic state into the ``(robot_obs, scene_obs)`` pair
``TabletopEnv.reset_to_state`` takes.

A symbolic state is a dict with the keys of :data:`STATE_KEYS`: ``led`` and ``lightbulb`` (0 or 1),
``slider`` (``"right"`` or ``"left"``), ``drawer`` (``"closed"`` or ``"open"``), ``red_block``,
``blue_block`` and ``pink_block`` (``"table"``, ``"slider_right"``, ``"slider_left"``, ``"drawer"``,
``"grasped"``, ``"stacked_top"`` or ``"stacked_bottom"``) and ``grasped`` (0 or 1).

Reproduced from CALVIN's ``multistep_sequences.py`` and ``evaluation/utils.py``, so that the same
seeds give the same chains and the same start layouts:

- the start states' order (the product of the value lists, ``led`` outermost, ``pink_block``
  innermost) and so each state's seed, its index;
- the order of the task names drawn from (:data:`CALVIN_TASK_ORDER`, CALVIN's, not
  ``tabletop_tasks()``'), the legacy ``RandomState`` draws (``choice(..., replace=False)``, the final
  ``shuffle`` under seed 0) and the rejection rule;
- the symbolic effects, quirks included: ``place_in_slider`` with the door on the right puts the
  block in ``slider_right``, although ``lift_*_slider`` treats that compartment as the covered one;
- the start layout's hash: pyhash's ``fnv1_32`` of ``str(state.values())``, which is FNV-1 with a
  zero offset basis (pyhash's default seed) over the string's UTF-16-LE bytes.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Mapping, Sequence

import numpy as np

from nlgoals.data.tabletop import SCENE_OBS_DIM

#: The symbolic state's keys, in CALVIN's order (the order ``str(state.values())`` hashes).
STATE_KEYS = ("led", "lightbulb", "slider", "drawer", "red_block", "blue_block", "pink_block", "grasped")
#: The values each key takes in a start state, in the order the 192 states are enumerated.
START_VALUES: dict[str, tuple] = {
    "led": (0, 1),
    "lightbulb": (0, 1),
    "slider": ("right", "left"),
    "drawer": ("closed", "open"),
    "red_block": ("table", "slider_right", "slider_left"),
    "blue_block": ("table", "slider_right", "slider_left"),
    "pink_block": ("table", "slider_right", "slider_left"),
    "grasped": (0,),
}
#: The blocks, in scene_obs order.
BLOCKS = ("red", "blue", "pink")
#: Chain length and CALVIN's number of chains.
CHAIN_LENGTH = 5
NUM_SEQUENCES = 1000

#: The 11 task categories; a chain never repeats one.
CATEGORY_NAMES = {
    1: "rotate_push",
    2: "slider",
    3: "drawer",
    4: "lift_table",
    5: "lift_slider",
    6: "lift_drawer",
    7: "place",
    8: "lights",
    9: "push_into_drawer",
    10: "stack",
    11: "unstack",
}

#: The 34 task names in the order CALVIN draws them from (its task table's order); the draws depend on it.
CALVIN_TASK_ORDER = (
    *(f"{verb}_{b}_block_{side}" for verb in ("rotate", "push") for b in BLOCKS for side in ("right", "left")),
    "move_slider_left",
    "move_slider_right",
    "open_drawer",
    "close_drawer",
    *(f"lift_{b}_block_{place}" for b in BLOCKS for place in ("table", "slider", "drawer")),
    "place_in_slider",
    "place_in_drawer",
    "stack_block",
    "unstack_block",
    "turn_on_lightbulb",
    "turn_off_lightbulb",
    "turn_on_led",
    "turn_off_led",
    "push_into_drawer",
)


def _category(task: str) -> int:
    if task.startswith(("rotate_", "push_")) and task != "push_into_drawer":
        return 1
    if task.startswith("lift_"):
        return {"table": 4, "slider": 5, "drawer": 6}[task.rsplit("_", 1)[1]]
    if task.startswith(("turn_on_", "turn_off_")):
        return 8
    fixed = {"move_slider": 2, "open_drawer": 3, "close_drawer": 3, "place_in": 7}
    fixed |= {"push_into_drawer": 9, "stack_block": 10, "unstack_block": 11}
    return next(c for prefix, c in fixed.items() if task.startswith(prefix))


#: Task name -> its category (1-11, :data:`CATEGORY_NAMES`).
TASK_CATEGORIES: dict[str, int] = {t: _category(t) for t in CALVIN_TASK_ORDER}

#: One way a task can apply: a condition (key -> the allowed values) and an effect (key -> new value).
Rule = tuple[dict[str, tuple], dict[str, object]]


def _rule(condition: Mapping[str, object], effect: Mapping[str, object]) -> Rule:
    # A bare value means "exactly this"; a tuple lists the allowed values.
    allowed = {k: v if isinstance(v, tuple) else (v,) for k, v in condition.items()}
    return allowed, dict(effect)


def _task_rules() -> dict[str, list[Rule]]:
    rules: dict[str, list[Rule]] = {}
    for b in BLOCKS:
        key = f"{b}_block"
        others = [f"{o}_block" for o in BLOCKS if o != b]
        # Rotating or pushing a block leaves it on the table: symbolically a no-op.
        for verb, side in itertools.product(("rotate", "push"), ("right", "left")):
            rules[f"{verb}_{key}_{side}"] = [_rule({key: "table", "grasped": 0}, {key: "table"})]
        held = {key: "grasped", "grasped": 1}
        rules[f"lift_{key}_table"] = [_rule({key: "table", "grasped": 0}, held)]
        # Only the compartment the door leaves uncovered can be reached.
        rules[f"lift_{key}_slider"] = [
            _rule({key: "slider_left", "slider": "right", "grasped": 0}, held),
            _rule({key: "slider_right", "slider": "left", "grasped": 0}, held),
        ]
        rules[f"lift_{key}_drawer"] = [_rule({key: "drawer", "drawer": "open", "grasped": 0}, held)]
        # CALVIN's placement names the door's side, not the open compartment's (kept for its draws).
        rules.setdefault("place_in_slider", []).extend(
            _rule({key: "grasped", "slider": side, "grasped": 1}, {key: f"slider_{side}", "grasped": 0})
            for side in ("right", "left")
        )
        rules.setdefault("place_in_drawer", []).append(
            _rule({key: "grasped", "drawer": "open", "grasped": 1}, {key: "drawer", "grasped": 0})
        )
        for other in others:
            rules.setdefault("stack_block", []).append(
                _rule(
                    {key: "grasped", other: "table", "grasped": 1},
                    {key: "stacked_top", other: "stacked_bottom", "grasped": 0},
                )
            )
            rules.setdefault("unstack_block", []).append(
                _rule({key: "stacked_top", other: "stacked_bottom", "grasped": 0}, {key: "table", other: "table"})
            )
        # Pushing a block off the table into the drawer needs the other two stowed in the cabinet.
        stowed = {o: ("slider_right", "slider_left") for o in others}
        rules.setdefault("push_into_drawer", []).append(
            _rule({key: "table", **stowed, "drawer": "open", "grasped": 0}, {key: "drawer", "grasped": 0})
        )
    for target, before, after in (("slider_left", "right", "left"), ("slider_right", "left", "right")):
        rules[f"move_{target}"] = [_rule({"slider": before, "grasped": 0}, {"slider": after})]
    rules["open_drawer"] = [_rule({"drawer": "closed", "grasped": 0}, {"drawer": "open"})]
    rules["close_drawer"] = [_rule({"drawer": "open", "grasped": 0}, {"drawer": "closed"})]
    for light in ("lightbulb", "led"):
        rules[f"turn_on_{light}"] = [_rule({light: 0, "grasped": 0}, {light: 1})]
        rules[f"turn_off_{light}"] = [_rule({light: 1, "grasped": 0}, {light: 0})]
    return {t: rules[t] for t in CALVIN_TASK_ORDER}


#: Task name -> the rules (condition, effect) by which it can apply, as CALVIN's task table.
TASK_RULES: dict[str, list[Rule]] = _task_rules()


def symbolic_start_states() -> list[dict]:
    """The 192 start states in CALVIN's order (index = seed): the product of :data:`START_VALUES`, filtered."""
    states = []
    for values in itertools.product(*START_VALUES.values()):
        places = values[4:7]
        # 1 or 2 blocks on the table, at most one per slider compartment.
        if places.count("table") in (1, 2) and places.count("slider_right") < 2 and places.count("slider_left") < 2:
            states.append(dict(zip(START_VALUES, values, strict=True)))
    return states


def successors(state: Mapping[str, object], task: str) -> list[dict]:
    """The states ``task`` can lead to from ``state``, one per matching rule (CALVIN wants exactly one)."""
    out = []
    for condition, effect in TASK_RULES[task]:
        if all(state[k] in allowed for k, allowed in condition.items()):
            out.append({**state, **effect})
    return out


def apply_task(state: Mapping[str, object], task: str) -> dict:
    """The state after ``task``; ValueError unless exactly one of its rules matches ``state``."""
    nexts = successors(state, task)
    if len(nexts) != 1:
        raise ValueError(f"{task}: {len(nexts)} matching preconditions in {dict(state)}")
    return nexts[0]


def is_valid_sequence(state: Mapping[str, object], tasks: Sequence[str]) -> bool:
    """CALVIN's acceptance test: each task in turn has exactly one matching rule, and no category repeats."""
    categories = [TASK_CATEGORIES[t] for t in tasks]
    if len(set(categories)) != len(categories):
        return False
    key = _key(state)
    for task in tasks:
        key = _step(key, CALVIN_TASK_ORDER.index(task))
        if key is None:
            return False
    return True


# The sampler draws ~7000 candidates per accepted chain, so it works on state tuples (values in
# STATE_KEYS order) and task indices, with the one-step transition memoised.


def _key(state: Mapping[str, object]) -> tuple:
    return tuple(state[k] for k in STATE_KEYS)


@functools.cache
def _step(key: tuple, task: int) -> tuple | None:
    # The next state if exactly one rule of the task matches, else None.
    nexts = successors(dict(zip(STATE_KEYS, key, strict=True)), CALVIN_TASK_ORDER[task])
    return _key(nexts[0]) if len(nexts) == 1 else None


_CATEGORY_OF = np.array([TASK_CATEGORIES[t] for t in CALVIN_TASK_ORDER])


def _draws(rng: np.random.RandomState, n: int) -> np.ndarray:
    # n draws of 5 task indices, each exactly as CALVIN's choice(tasks, 5, replace=False): the legacy
    # choice is permutation(34)[:5], i.e. arange(34) shuffled in place, done here row by row.
    perms = np.tile(np.arange(len(CALVIN_TASK_ORDER)), (n, 1))
    shuffle = rng.shuffle
    for row in perms:
        shuffle(row)
    return perms[:, :CHAIN_LENGTH]


def _sequences_for_state(state: Mapping[str, object], count: int, seed: int) -> list[list[str]]:
    # CALVIN seeds the global legacy generator with the state's index; a RandomState draws the same.
    rng = np.random.RandomState(seed)
    start = _key(state)
    first_ok = np.array([_step(start, t) is not None for t in range(len(CALVIN_TASK_ORDER))])
    found: list[list[str]] = []
    while len(found) < count:
        # Small batches: draws past the last accepted one are wasted (about 7000 draws per chain).
        draws = _draws(rng, 2048)
        # Cheap vectorised rejections first (categories, first task); then the chain, in draw order.
        cats = np.sort(_CATEGORY_OF[draws], axis=1)
        keep = (np.diff(cats, axis=1) != 0).all(axis=1) & first_ok[draws[:, 0]]
        for draw in draws[keep].tolist():
            key = start
            for t in draw:
                key = _step(key, t)
                if key is None:
                    break
            else:
                found.append([CALVIN_TASK_ORDER[t] for t in draw])
                if len(found) == count:
                    break
    return found


def sample_sequences(num_sequences: int = NUM_SEQUENCES) -> list[tuple[dict, list[str]]]:
    """CALVIN's evaluation chains as (start state, 5 task names), drawn and shuffled with CALVIN's seeds.

    The chains are ``np.array_split`` over the 192 start states (for 1000: 40 states get 6, the rest
    5); state ``i``'s are drawn under legacy seed ``i`` by ``choice(CALVIN_TASK_ORDER, 5,
    replace=False)`` until that many pass :func:`is_valid_sequence`. The state-major list is then
    shuffled by a legacy ``RandomState(0).shuffle``, as CALVIN's ``np.random.shuffle`` under
    ``temp_seed(0)``. This matches CALVIN's ``get_sequences`` draw for draw. Each entry has its own
    copy of the state dict (CALVIN's share one per start state). About 10 s for 1000.
    """
    states = symbolic_start_states()
    counts = [len(part) for part in np.array_split(np.arange(num_sequences), len(states))]
    chains = [
        (dict(state), seq)
        for i, (state, count) in enumerate(zip(states, counts, strict=True))
        for seq in _sequences_for_state(state, count, i)
    ]
    np.random.RandomState(0).shuffle(chains)
    return chains


# Physical start (CALVIN's get_env_state_for_initial_condition).

#: The neutral arm: TCP at q0 (our FK; CALVIN's hard-coded values agree to 1e-8), width 0.08, the
#: seven q0 joints (spec §2.1; CALVIN's literal array differs from q0 by < 1e-5 rad) and gripper +1.
#: ``TabletopEnv`` puts the arm here on construction and on every sampled ``reset`` (then its
#: physics step lets the position motors take the arm's weight: a few 1e-5 rad).
NEUTRAL_ROBOT_OBS = np.array(
    [
        *(0.025868893158166893, -0.2313128971259907, 0.5712807961255069),
        *(3.0904541129846304, -0.02908596318840669, 1.5001358487887284),
        0.08,
        *(-1.21779206, 1.03987646, 2.11978261, -2.34205014, -0.87015947, 1.64119353, 0.55344866),
        1.0,
    ]
)
#: The robot state CALVIN's evaluation resets every chain to (``get_env_state_for_initial_condition``'s
#: literal, 8 digits): the neutral arm as CALVIN recorded it, within 1e-5 rad of q0. Chains start
#: here, so that our evaluator and CALVIN's own loop on our env start from the same bits.
CALVIN_START_ROBOT_OBS = np.array(
    [
        *(0.02586889, -0.2313129, 0.5712808),
        *(3.09045411, -0.02908596, 1.50013585),
        0.07999963,
        *(-1.21779124, 1.03987629, 2.11978254, -2.34205014, -0.87015899, 1.64119093, 0.55344928),
        1.0,
    ]
)
#: scene_obs indices: door, drawer, button, switch, bulb, LED, then 6 per block (xyz, Euler xyz).
SLIDE, DRAWER, BUTTON, SWITCH, LIGHTBULB, LED = range(6)
BLOCK_OFFSET = {"red": 6, "blue": 12, "pink": 18}
#: The joint values of an open drawer, a door on the left and a switch that lights the bulb.
DRAWER_OPEN, SLIDE_LEFT, SWITCH_ON = 0.22, 0.28, 0.088
#: CALVIN's block centres (m): the two table spots and one per slider compartment.
TABLE_SPOTS = (
    (5.00000896e-02, -1.20000177e-01, 4.59990009e-01),
    (2.29995412e-01, -1.19995140e-01, 4.59990010e-01),
)
SLIDER_SPOTS = {
    "slider_left": (-2.40851662e-01, 9.24044687e-02, 4.60990009e-01),
    "slider_right": (7.03416330e-02, 9.24044687e-02, 4.60990009e-01),
}
#: Each block's yaw is uniform in pi/2 +- pi/8 (roll and pitch 0).
YAW_RANGE = (np.pi / 2 - np.pi / 8, np.pi / 2 + np.pi / 8)


def fnv1_32(data: bytes, basis: int = 0) -> int:
    """FNV-1 32-bit of ``data`` from offset ``basis`` (0: pyhash's ``fnv1_32()`` default, not FNV's 0x811c9dc5)."""
    h = basis
    for byte in data:
        h = (h * 0x01000193) & 0xFFFFFFFF
        h ^= byte
    return h


def state_repr(state: Mapping[str, object]) -> str:
    """``str(state.values())`` for ``state`` as CALVIN builds it (keys in :data:`STATE_KEYS` order, plain ints)."""
    # Canonicalised so that key order or numpy scalars in the caller's dict cannot change the seed.
    values = (int(v) if isinstance(v, (int, np.integer)) else str(v) for v in (state[k] for k in STATE_KEYS))
    return f"dict_values([{', '.join(map(repr, values))}])"


def layout_seed(state: Mapping[str, object]) -> int:
    """The seed of ``state``'s table-spot shuffle and yaws: pyhash ``fnv1_32`` of :func:`state_repr`."""
    # pyhash hashes a str as its UTF-16 code units, little-endian, without the BOM.
    return fnv1_32(state_repr(state).encode("utf-16-le"))


def physical_start(state: Mapping[str, object]) -> tuple[np.ndarray, np.ndarray]:
    """``(robot_obs (15,), scene_obs (24,))`` for a start state, as CALVIN's ``get_env_state_for_initial_condition``:
    the robot at :data:`CALVIN_START_ROBOT_OBS`.

    Door 0.28 if ``"left"``, drawer 0.22 if open, button 0, switch 0.088 if the bulb is on, bulb
    and LED copied. Blocks in the slider sit at its compartment's spot; on the table red takes
    spot 0, blue spot 1 if red is on the table (else 0), pink spot 1, the two spots shuffled and
    the yaws (red, blue, pink) drawn by a legacy RandomState seeded with :func:`layout_seed`.
    """
    rng = np.random.RandomState(layout_seed(state))
    table = [np.array(p) for p in TABLE_SPOTS]
    rng.shuffle(table)
    scene = np.zeros(SCENE_OBS_DIM)
    scene[SLIDE] = SLIDE_LEFT if state["slider"] == "left" else 0.0
    scene[DRAWER] = DRAWER_OPEN if state["drawer"] == "open" else 0.0
    scene[SWITCH] = SWITCH_ON if state["lightbulb"] == 1 else 0.0
    scene[LIGHTBULB] = state["lightbulb"]
    scene[LED] = state["led"]
    table_spot = {"red": 0, "blue": 1 if state["red_block"] == "table" else 0, "pink": 1}
    for b in BLOCKS:
        k, place = BLOCK_OFFSET[b], state[f"{b}_block"]
        if place in SLIDER_SPOTS:
            scene[k : k + 3] = SLIDER_SPOTS[place]
        elif place == "table":
            scene[k : k + 3] = table[table_spot[b]]
        else:
            raise ValueError(f"{b}_block: no physical start for a block at {place!r}")
        # Drawn for every block in this order whatever its place, as CALVIN does.
        scene[k + 5] = rng.uniform(*YAW_RANGE)
    return CALVIN_START_ROBOT_OBS.copy(), scene
