"""Type stubs for the native module ``nlgoals_rs._native``."""

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

_Triple = tuple[int, int, int]

class BotError(RuntimeError):
    """The BabyAI bot cannot go on where Minigrid's bot would crash or hang."""

    #: ``"assertion"``, ``"no_matching_object"``, ``"nothing_to_explore"``, ``"no_drop_position"``,
    #: ``"disappeared_box"`` or ``"replan_limit"``.
    kind: str

class Rng:
    """numpy's ``Generator(PCG64(SeedSequence(seed)))``, bit for bit, with Minigrid's helpers."""

    def __init__(self, seed: int) -> None: ...
    def integers(self, low: int, high: int) -> int:
        """``integers(low, high)``, high exclusive."""
    def uniform(self, low: float = 0.0, high: float = 1.0) -> float:
        """``uniform(low, high)``."""
    def mixed(
        self,
        ops: npt.NDArray[np.uint8],
        int_low: npt.NDArray[np.int64],
        int_high: npt.NDArray[np.int64],
        float_low: npt.NDArray[np.float64],
        float_high: npt.NDArray[np.float64],
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """Op 0 draws ``integers(int_low[k], int_high[k])``, op 1 ``uniform(float_low[k], float_high[k])``."""
    def rand_bool(self) -> bool:
        """Minigrid ``_rand_bool``."""
    def rand_elem(self, seq: Any) -> Any:
        """Minigrid ``_rand_elem``."""
    def rand_subset(self, seq: Any, n: int) -> list[Any]:
        """Minigrid ``_rand_subset``."""
    def rand_color(self) -> str:
        """Minigrid ``_rand_color``."""
    def rand_pos(self, x_low: int, x_high: int, y_low: int, y_high: int) -> tuple[int, int]:
        """Minigrid ``_rand_pos``."""
    def get_state(self) -> tuple[int, int, int | None]:
        """``(state, inc, buffered 32-bit half or None)``."""
    def set_state(self, state: tuple[int, int, int | None]) -> None:
        """Restore a ``get_state`` value."""

class GridEnv:
    """A Minigrid world with an agent, built from an explicit state."""

    @staticmethod
    def from_encoding(
        encoding: npt.NDArray[np.uint8],
        agent_pos: tuple[int, int],
        agent_dir: int,
        carrying: _Triple | None = None,
        contents: dict[tuple[int, int], _Triple] | None = None,
        carrying_contents: _Triple | None = None,
        door_flags: dict[tuple[int, int], tuple[bool, bool]] | None = None,
        max_steps: int = 100,
        agent_view_size: int = 7,
        see_through_walls: bool = False,
        mission: str = "",
    ) -> GridEnv:
        """Build from a ``(width, height, 3)`` encoding, agent pose, carried object and box contents."""
    def step(self, action: int) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """One action; ``(obs, reward, terminated, truncated, info)``."""
    def step_many(
        self, actions: npt.NDArray[np.int64], obs_out: npt.NDArray[np.uint8] | None = None
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """A whole action sequence in Rust; observations into ``obs_out`` ``(n, V, V, 3)``."""
    def observation(self) -> dict[str, Any]:
        """``{"image", "direction", "mission"}`` as Minigrid's ``gen_obs``."""
    def visibility(self) -> npt.NDArray[np.bool_]:
        """Visibility mask ``(V, V)`` indexed ``[vx][vy]``."""
    def grid_encoding(self) -> npt.NDArray[np.uint8]:
        """``grid.encode()``, ``(width, height, 3)``."""
    def full_encoding(self) -> npt.NDArray[np.uint8]:
        """``FullyObsWrapper`` image."""
    def render(self, tile_size: int = 32, highlight: bool = True) -> npt.NDArray[np.uint8]:
        """Full frame ``(height*ts, width*ts, 3)``."""
    def render_agent_view(self, tile_size: int = 8) -> npt.NDArray[np.uint8]:
        """Agent-POV frame ``(V*ts, V*ts, 3)``."""
    def render_many(self, out: npt.NDArray[np.uint8], tile_size: int = 32, highlight: bool = True) -> None:
        """Render the current state into every frame of ``out``."""
    def box_contents(self, x: int, y: int) -> _Triple | None:
        """Contents of the box at ``(x, y)``."""
    def reset(self, seed: int | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        """Generate a new episode (level envs only); ``seed`` restarts the stream, None continues it."""
    @property
    def level_id(self) -> str | None: ...
    @property
    def rejections(self) -> int:
        """Generation attempts rejected during the last reset."""
    @property
    def rng_state(self) -> tuple[int, int, int | None]: ...
    @rng_state.setter
    def rng_state(self, state: tuple[int, int, int | None]) -> None: ...
    @property
    def level_memory(self) -> tuple[int, int] | None:
        """LevelGen's never-cleared ``locked_room``."""
    @level_memory.setter
    def level_memory(self, memory: tuple[int, int] | None) -> None: ...
    @property
    def agent_pos(self) -> tuple[int, int]: ...
    @property
    def agent_dir(self) -> int: ...
    @property
    def carrying(self) -> _Triple | None: ...
    @property
    def step_count(self) -> int: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def agent_view_size(self) -> int: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def mission(self) -> str: ...
    @property
    def bot_mode(self) -> str:
        """``"faithful"`` (Minigrid's bot, the default) or ``"fixed"``; setting drops the current bot."""
    @bot_mode.setter
    def bot_mode(self, mode: str) -> None: ...
    def bot_action(self) -> int:
        """The BabyAI bot's action for the current state; the bot then follows every step."""
    def bot_plan(self) -> list[str]:
        """The bot's subgoal stack, bottom first (empty before the first ``bot_action``)."""
    def solve(self) -> dict[str, Any]:
        """Play the bot to the episode's end: ``actions``, ``rewards``, ``terminated``,
        ``truncated``, ``success``, ``error``, ``error_kind``."""

def render_tile(
    obj: _Triple | None, agent_dir: int | None = None, highlight: bool = False, tile_size: int = 32
) -> npt.NDArray[np.uint8]:
    """One tile as Minigrid's ``Grid.render_tile``."""

def make(
    level_id: str,
    seed: int | None = None,
    max_steps: int | None = None,
    agent_view_size: int = 7,
    done_actions: bool = False,
    confound: list[tuple[str, str]] | None = None,
    decorrelate: bool = False,
    decorrelation: str = "recolour",
) -> GridEnv:
    """A BabyAI level by id, reset with ``seed`` (identical to Minigrid's for Minigrid ids).

    ``confound`` pairs ``(type, colour)``; ``decorrelate`` breaks them (the test env), each scene then
    showing a witness obtained by ``decorrelation``: ``"recolour"`` (the thesis reference's in-place
    recolouring of the first eligible distractor) or ``"reject"`` (regenerate until one exists).
    """

def solve_seeds(
    level_id: str,
    seeds: list[int],
    bot_mode: str = "faithful",
    max_steps: int | None = None,
    agent_view_size: int = 7,
    done_actions: bool = False,
    confound: list[tuple[str, str]] | None = None,
    decorrelate: bool = False,
    decorrelation: str = "recolour",
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint32], npt.NDArray[np.bool_], list[str | None]]:
    """The bot's episode for every seed, in parallel: ``(actions, lengths, success, error_kinds)``."""

def level_ids(origin: str | None = None) -> list[str]:
    """Level ids; ``origin`` in {"minigrid", "babyai", "thesis"} filters."""

def level_goal(level_id: str) -> list[tuple[str, str]] | None:
    """What the level's instruction always names, ``(attribute, value)`` pairs (``[("type", "key")]``,
    ``[("type", "ball"), ("colour", "red")]``, ``[("position", "bottom-right")]``), or None."""

def level_naming(goal: list[tuple[str, str]] | tuple[str, str]) -> str | None:
    """The level whose instruction always names exactly ``goal``, or None."""

#: The thesis' confound as a ``--confound`` spec, ``"key:red"``.
THESIS_CONFOUND: str

class Confound:
    """Confounded pairs, ``(type, colour)`` or ``(look, region)``, parsed by the gridworld's one parser."""

    def __init__(self, pairs: str | list[tuple[str, str]]) -> None:
        """From a ``--confound`` spec (``"key:red,red ball:bottom-right-corner"``, ``"none"``) or a list of
        pairs (either side first)."""
    @property
    def pairs(self) -> list[tuple[str, str]]:
        """The pairs, ``(type, colour)`` each, then ``(look, region)`` each."""
    @property
    def has_positions(self) -> bool:
        """Whether a pair ties a look to a region."""
    def sides(self) -> list[tuple[list[tuple[str, str]], list[tuple[str, str]]]]:
        """Both sides of every pair, each a list of ``(attribute, value)`` pairs."""
    def confounding(self, goal: list[tuple[str, str]] | tuple[str, str]) -> list[list[tuple[str, str]]]:
        """The sides that make an object the confound's when the instruction names ``goal``."""
    def twins(self, a: list[tuple[str, str]] | tuple[str, str], b: list[tuple[str, str]] | tuple[str, str]) -> bool:
        """Whether instructions naming ``a`` and ``b`` name the two sides of one pair exactly."""

class GoalJudge:
    """Which faced cells hold a level's goal, and which its confound's."""

    def __init__(self, level_id: str, confound: Confound) -> None:
        """For a level whose instruction names a fixed goal, under ``confound``."""
    @property
    def goal(self) -> list[tuple[str, str]]:
        """What the level's instruction names."""
    def goal_at(self, cells: npt.NDArray[np.uint8], positions: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
        """``(N,)`` whether each faced cell (``(N, 3)`` encodings at ``(N, 2)`` positions) holds the goal."""
    def confound_at(self, cells: npt.NDArray[np.uint8], positions: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
        """``(N,)`` whether each faced cell holds an object the confound owns for the goal."""

class VecEnv:
    """``num_envs`` copies of a level stepped in Rust across cores; same-step auto-reset."""

    def __init__(
        self,
        level_id: str,
        num_envs: int,
        seed: int | None = None,
        max_steps: int | None = None,
        agent_view_size: int = 7,
        done_actions: bool = False,
        confound: list[tuple[str, str]] | None = None,
        decorrelate: bool = False,
        decorrelation: str = "recolour",
        bot_mode: str = "faithful",
        autoreset: bool = True,
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def autoreset(self) -> bool:
        """Whether ended episodes reset within ``step``; without, an ended env stays as it ended."""
    def __len__(self) -> int: ...
    def missions(self) -> list[str]:
        """Current missions (a fresh list)."""
    def reset(
        self, seed: int | None = None, seeds: Sequence[int] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Reset all envs (env ``i`` with ``seed + i``, or with ``seeds[i]``); returns ``(obs, info)``."""
    def step(
        self, actions: npt.NDArray[np.int64]
    ) -> tuple[dict[str, Any], npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_], dict[str, Any]]:
        """Step every env; arrays are owned by the VecEnv and overwritten by the next call."""
    def bot_actions(self, out: npt.NDArray[np.int64] | None = None) -> npt.NDArray[np.int64]:
        """The bot's action for every env, in parallel; ``-1`` where the bot failed."""
    def render(
        self, tile_size: int = 28, highlight: bool = False, out: npt.NDArray[np.uint8] | None = None
    ) -> npt.NDArray[np.uint8]:
        """Every env's full frame (num_envs, H, W, 3), in parallel; Minigrid's ``get_frame`` per env."""
    def front_cells(self, out: npt.NDArray[np.uint8] | None = None) -> npt.NDArray[np.uint8]:
        """Minigrid's (type, colour, state) encoding of the cell each agent faces, (num_envs, 3)."""
    def front_positions(self, out: npt.NDArray[np.int64] | None = None) -> npt.NDArray[np.int64]:
        """The grid position ``(x, y)`` of the cell each agent faces, (num_envs, 2)."""
    def bot_error(self, i: int) -> str | None:
        """Why the bot failed on env ``i`` this episode, or None."""

class DatasetError(ValueError):
    """A dataset file is missing, incomplete or damaged."""

    #: The file at fault.
    path: str
    #: Byte offset in it, when known.
    offset: int | None

class Dataset:
    """Episodes of a generated dataset (a directory with ``manifest.json``, or one ``.mcap`` shard):
    random access, filters and batched re-rendering in Rust. Picklable (re-opens by path), fork-safe."""

    def __init__(self, path: str | os.PathLike[str]) -> None: ...
    def __len__(self) -> int: ...
    def __getitem__(self, i: int) -> dict[str, Any]:
        """Episode ``i``: ``grids`` (L, W, H, 3) uint8 for the L = length + 1 states, ``agent_pos``
        (L, 2), ``agent_dir`` (L,), ``carrying`` (L, 3), ``actions`` (length,), ``rewards`` (length,),
        and ``mission``, ``paraphrase``, ``level``, ``task``, ``seed``, ``split``, ``index``, ``retries``,
        ``success``, ``max_steps``, ``post_action``, ``post_reward``."""
    @property
    def path(self) -> str: ...
    @property
    def tasks(self) -> list[str]:
        """Task (level) names; task id = index."""
    @property
    def manifest(self) -> dict[str, Any] | None:
        """``manifest.json`` (None for a single shard)."""
    def info(self) -> dict[str, npt.NDArray[Any]]:
        """Per-episode ``id``, ``split`` (0 train / 1 val), ``task``, ``length``, ``success``, from the index."""
    def filter(
        self, split: str | None = None, levels: list[str] | None = None, tasks: list[int] | None = None
    ) -> Dataset:
        """A view with only the matching episodes (filters combine)."""
    def render(self, i: int, tile_size: int = 28) -> npt.NDArray[np.uint8]:
        """Episode ``i``'s frames (L, H, W, 3): Minigrid's full render of each stored state."""
    def batch(
        self,
        indices: npt.NDArray[np.int64],
        tile_size: int = 28,
        frames: str = "all",
        convention: str = "reference",
        text: str = "mission",
        threads: int = 0,
        out: npt.NDArray[np.uint8] | None = None,
        frame_size: int | None = None,
    ) -> dict[str, Any]:
        """A padded batch (padding repeats the last element): ``frames`` (B, S, H, W, 3), ``directions``,
        ``actions``, ``rewards`` (B, S), ``seq_lens``, ``length``, ``task``, ``index`` (B,), ``text``.
        ``frames='first_last'`` gives S = 2 and no actions/rewards. ``convention='reference'`` puts the
        bot's post-success action in the final state's slot, ``'states'`` puts -1 there. ``out``: a
        (B, S' >= S, H, W, 3) uint8 buffer to render into (padded to S'), returned as ``frames``.
        ``frame_size``: square frames of that many pixels for grids of any size (each episode at the
        largest tile that fits, centred, black border); overrides ``tile_size``."""
    def verify(self) -> None:
        """Compare every shard's SHA-256 with the manifest."""

def parse_gen_args(argv: list[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``gen-dataset`` flags to ``(config, options)``; ValueError with the usage on a bad flag."""

def generate_dataset(
    config: str, out: str | os.PathLike[str], part: int = 0, num_parts: int = 1, workers: int = 0, resume: bool = False
) -> dict[str, Any]:
    """Generate part ``part`` of ``num_parts`` of the dataset ``config`` (JSON) into ``out``."""

def gen_dataset_main(argv: list[str]) -> tuple[list[str], list[str], int, bool]:
    """Run ``gen-dataset`` with these flags (progress bar on stderr)."""

def finalize_dataset(out: str | os.PathLike[str]) -> dict[str, Any]:
    """Check every shard in ``out`` and write ``manifest.json``; returns it."""

def import_babyai_dataset(
    config: str,
    out: str | os.PathLike[str],
    episodes: Sequence[dict[str, Any]],
    workers: int = 0,
    resume: bool = False,
) -> dict[str, Any]:
    """Rebuild the BabyAI dataset ``config`` (JSON) into ``out`` from its own episodes (dicts as
    ``Dataset.__getitem__`` gives, uint8 states and actions, float32 rewards), each placed where the
    plan puts its (task, seed); returns the run report. Errors name the episode and field."""

def part_shards(config: str, part: int, num_parts: int) -> list[str]:
    """The shard files of one part, in order."""

class TabletopSnapshot:
    """The oracle's view of the tabletop at one moment (opaque; pass it to ``completed_tasks``)."""

    def scene_info(self) -> dict[str, Any]:
        """CALVIN's ``scene_info`` layout: ``movable_objects`` (pos, orn xyzw, velocities, contacts as
        (body, link) pairs), ``doors``, ``buttons``, ``switches``, ``lights``, ``robot_contacts``."""

def tabletop_tasks() -> list[str]:
    """CALVIN's 34 task names, in the oracle's fixed order."""

def paraphrase_mission(mission: str, seed: int) -> str:
    """The thesis' synonym substitutions (Table 4.8) of a BabyAI mission, seeded; other shapes unchanged."""

def tabletop_instructions(task: str) -> tuple[list[str], str]:
    """(training phrasings, held-out phrasing) of ``task``; ValueError for an unknown task."""

class TabletopDataset:
    """Episodes of a tabletop dataset (``gen-dataset --preset tabletop-play|tabletop-lang``). Picklable."""

    def __init__(self, path: str | os.PathLike[str]) -> None: ...
    def __len__(self) -> int: ...
    def __getitem__(self, i: int) -> dict[str, Any]:
        """``robot_obs`` (L, 15), ``scene_obs`` (L, 24), ``actions``/``rel_actions`` (L-1, 7) float64,
        ``windows`` and ``attempts`` (lists of dicts), ``split``, ``index``, ``task``, ``level``, ``seed``,
        ``retries``, ``instruction``, ``window_start``, ``length``, ``success``."""
    @property
    def tasks(self) -> list[str]: ...
    @property
    def manifest(self) -> dict[str, Any] | None: ...
    @property
    def cameras(self) -> list[str]: ...
    def frames(self, i: int, camera: str = "rgb_static", start: int = 0, stop: int | None = None) -> np.ndarray:
        """(n, H, W, 3) uint8 (RGB cameras) or (n, H, W) float32 metres (depth)."""
    def info(self) -> dict[str, np.ndarray]:
        """``split`` (0 train, 1 val), ``task``, ``length`` per episode, from the index."""

class TabletopEnv:
    """The CALVIN-like tabletop (one of CALVIN's scenes A-D; D by default) on rapier3d, with
    CALVIN's state vectors and actions (``nlgoals_rs.calvin.CalvinEnv`` wraps it in CALVIN's
    nested observation and ``info`` layout).

    Observations are dicts of fresh arrays: ``robot_obs`` float64 (15,), ``scene_obs`` float64 (24,),
    and with ``cameras=True`` ``rgb_static`` uint8 (200, 200, 3), ``depth_static`` float32 (200, 200),
    ``rgb_gripper`` uint8 (84, 84, 3), ``depth_gripper`` float32 (84, 84) (eye-space depth, metres)."""

    def __init__(self, cameras: bool = False, scene: str = "D") -> None: ...
    @property
    def scene(self) -> str:
        """CALVIN's name of the scene, e.g. ``calvin_scene_D``."""
    def reset(self, seed: int | None = None) -> dict[str, npt.NDArray[Any]]:
        """A sampled start (CALVIN §1.5); without ``seed`` the next seed of the env's stream."""
    def reset_for_task(self, task: str, seed: int | None = None) -> dict[str, npt.NDArray[Any]]:
        """A sampled start made ready for ``task``'s scripted expert (e.g. the LED on for ``turn_off_led``)."""
    def reset_to_state(self, robot_obs: npt.ArrayLike, scene_obs: npt.ArrayLike) -> dict[str, npt.NDArray[Any]]:
        """Reset to CALVIN state vectors (15,) and (24,): velocities zero, one physics step."""
    def step(self, action: npt.ArrayLike, kind: str = "relative") -> dict[str, npt.NDArray[Any]]:
        """One control step; ``kind`` "relative" (7 entries), "absolute" (7: position, Euler,
        gripper; or 8: position, quaternion xyzw, gripper) or {"joint_relative", "joint_absolute"}
        (8 entries)."""
    def observation(self) -> dict[str, npt.NDArray[Any]]:
        """The current observation."""
    def render_cameras(self) -> dict[str, npt.NDArray[Any]]:
        """Both cameras' RGB and depth images now, whether or not observations include them."""
    def snapshot(self) -> TabletopSnapshot:
        """The oracle's snapshot now."""
    def completed_tasks(
        self, since: TabletopSnapshot, until: TabletopSnapshot | None = None, strict: bool = False
    ) -> list[str]:
        """Tasks done from ``since`` to ``until`` (default: now), in ``tabletop_tasks()`` order, by
        CALVIN's code; ``strict``: ``push_into_drawer`` also needs the robot off the block at the end."""
    def expert_action(self, task: str, replan: bool = False) -> npt.NDArray[np.float64] | None:
        """The scripted expert's next relative action (7,) for ``task``, or None once its plan is done;
        ValueError if it cannot start here."""
    @property
    def cameras(self) -> bool: ...
    @property
    def seed(self) -> int | None:
        """The seed of the last sampled start."""

class TabletopVecEnv:
    """``num_envs`` tabletops stepped in parallel on a pool of ``threads`` threads (0: one per core);
    env ``i`` equals a ``TabletopEnv`` given the same calls, bit for bit. No auto-reset."""

    def __init__(
        self, num_envs: int, cameras: bool = False, seed: int | None = None, threads: int = 0, scene: str = "D"
    ) -> None: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def scene(self) -> str:
        """CALVIN's name of the envs' scene."""
    @property
    def cameras(self) -> bool: ...
    @property
    def seeds_used(self) -> list[int | None]:
        """Each env's seed of its last sampled start."""
    def __len__(self) -> int: ...
    def reset(self, seed: int | None = None, seeds: Sequence[int] | None = None) -> dict[str, npt.NDArray[Any]]:
        """Sampled starts: env ``i`` with ``seed + i``, ``seeds[i]``, or its stream's next seed."""
    def reset_to_state(
        self, robot_obs: npt.NDArray[np.float64], scene_obs: npt.NDArray[np.float64]
    ) -> dict[str, npt.NDArray[Any]]:
        """Reset env ``i`` to ``robot_obs[i]`` (N, 15) and ``scene_obs[i]`` (N, 24)."""
    def step(self, actions: npt.NDArray[np.float64], kind: str = "relative") -> dict[str, npt.NDArray[Any]]:
        """Step every env: actions (N, 7) relative, (N, 7) or (N, 8) absolute, (N, 8) joint kinds."""
    def observation(self) -> dict[str, npt.NDArray[Any]]:
        """The current observations."""
    def snapshots(self) -> list[TabletopSnapshot]:
        """Every env's oracle snapshot now."""
    def completed_tasks(self, since: Sequence[TabletopSnapshot], strict: bool = False) -> list[list[str]]:
        """For each env, the tasks done from ``since[i]`` to now."""
