"""Gymnasium access to the levels: `BabyAIEnv`, and registration under our own namespace.

Every level id is registered as ``nlgoals/<id>``, e.g. ``gymnasium.make("nlgoals/BabyAI-GoToLocal-v0")``,
so it can sit beside Minigrid's own ``BabyAI-*`` ids. Observation and action spaces are Minigrid's,
``Dict(image=Box(0, 255, (V, V, 3), uint8), direction=Discrete(4), mission=...)`` and ``Discrete(7)``,
with the mission a Gymnasium ``Text`` (printable ASCII, at most 512 characters).
``render_mode="rgb_array"`` renders Minigrid's full frame (tile 32, highlighted).

The CALVIN-like tabletop is ``nlgoals/Tabletop-v0`` (`TabletopGymEnv`): CALVIN's relative actions,
its state vectors (and optionally both RGB-D cameras) as observations, and a reward from the task
oracle when a task is given.
"""

from __future__ import annotations

import contextlib
import string
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

import nlgoals_rs

NAMESPACE = "nlgoals"


#: The characters a mission may hold: printable ASCII without line breaks or tabs.
MISSION_CHARSET = string.ascii_letters + string.digits + string.punctuation + " "
#: Longest mission the observation space admits (Baby Language's longest are under 200).
MISSION_MAX_LENGTH = 512


def mission_space() -> spaces.Text:
    """The ``mission`` entry's space: Gymnasium's ``Text`` (so the spaces serialise, e.g. into Minari
    datasets) over :data:`MISSION_CHARSET`, where Minigrid uses its own string space."""
    return spaces.Text(max_length=MISSION_MAX_LENGTH, min_length=0, charset=MISSION_CHARSET)


class BabyAIEnv(gymnasium.Env):
    """A BabyAI level as a Gymnasium env, backed by the Rust core.

    Keyword arguments are those of :func:`nlgoals_rs.make` plus ``render_mode``, ``tile_size`` and
    ``highlight`` for :meth:`render`. Pickling keeps the level, the random stream and the episode
    so far (it is replayed on unpickling, which is exact because steps draw no randomness), the
    bot included: it is started again at the step it was first asked for advice.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        level_id: str,
        render_mode: str | None = None,
        max_steps: int | None = None,
        agent_view_size: int = 7,
        tile_size: int = 32,
        highlight: bool = True,
        confound: list[tuple[str, str]] | None = None,
        decorrelate: bool = False,
        done_actions: bool = False,
        decorrelation: str = "recolour",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.level_id = level_id
        if confound is not None:  # pairs as JSON gives them back (env specs, Minari): lists
            confound = [tuple(p) if isinstance(p, list) else p for p in confound]
        self._kwargs = {
            "max_steps": max_steps,
            "agent_view_size": agent_view_size,
            "confound": confound,
            "decorrelate": decorrelate,
            "decorrelation": decorrelation,
            "done_actions": done_actions,
        }
        self.render_mode = render_mode
        self.tile_size = tile_size
        self.highlight = highlight
        self.native = nlgoals_rs.make(level_id, **self._kwargs)
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (agent_view_size, agent_view_size, 3), np.uint8),
                "direction": spaces.Discrete(4),
                "mission": mission_space(),
            }
        )
        self.action_space = spaces.Discrete(7)
        self._episode: tuple[Any, Any, list[int]] | None = None
        #: Step of the episode at which the bot was first asked for advice.
        self._bot_since: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        start = nlgoals_rs.Rng(seed).get_state() if seed is not None else self.native.rng_state
        self._episode = (start, self.native.level_memory, [])
        self._bot_since = None
        return self.native.reset(seed=seed)

    def step(self, action):
        if self._episode is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        obs, reward, terminated, truncated, info = self.native.step(int(action))
        self._episode[2].append(int(action))
        return obs, reward, terminated, truncated, info

    def bot_action(self) -> int:
        """The BabyAI bot's action for the current state (see ``GridEnv.bot_action``)."""
        if self._episode is None:
            raise gymnasium.error.ResetNeeded("call reset() before bot_action()")
        if self._bot_since is None:
            self._bot_since = len(self._episode[2])
        return self.native.bot_action()

    def solve(self) -> dict[str, Any]:
        """Play the bot to the end of the episode (see ``GridEnv.solve``)."""
        if self._episode is None:
            raise gymnasium.error.ResetNeeded("call reset() before solve()")
        if self._bot_since is None:
            self._bot_since = len(self._episode[2])
        result = self.native.solve()
        self._episode[2].extend(int(a) for a in result["actions"])
        return result

    def render(self):
        if self.render_mode == "rgb_array":
            return self.native.render(self.tile_size, self.highlight)
        return None

    @property
    def mission(self) -> str:
        return self.native.mission

    @property
    def max_steps(self) -> int:
        return self.native.max_steps

    @property
    def agent_pos(self) -> tuple[int, int]:
        return self.native.agent_pos

    @property
    def agent_dir(self) -> int:
        return self.native.agent_dir

    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k != "native"}
        state["_rng_now"] = self.native.rng_state
        state["_memory_now"] = self.native.level_memory
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        rng_now, memory_now = state.pop("_rng_now"), state.pop("_memory_now")
        self.__dict__.update(state)
        self.native = nlgoals_rs.make(self.level_id, **self._kwargs)
        if self._episode is not None:
            start, memory, actions = self._episode
            self.native.rng_state = start
            self.native.level_memory = memory
            self.native.reset()
            for t, a in enumerate(actions):
                if t == self._bot_since:
                    self._bot_action_quietly()
                self.native.step(a)
            if self._bot_since == len(actions):
                self._bot_action_quietly()
        self.native.rng_state = rng_now
        self.native.level_memory = memory_now

    def _bot_action_quietly(self) -> None:
        # Replaying restarts the bot where it was started; a failure is raised on next use.
        with contextlib.suppress(nlgoals_rs.BotError):
            self.native.bot_action()


#: The tabletop's Gymnasium id.
TABLETOP_ID = f"{NAMESPACE}/Tabletop-v0"
#: Its episode limit: CALVIN's multi-task language-control evaluation gives each task 240 steps.
TABLETOP_MAX_EPISODE_STEPS = 240
#: Far planes of the static and gripper cameras (m): the depth of pixels that see nothing.
TABLETOP_DEPTH_FAR = {"depth_static": 10.0, "depth_gripper": 2.0}


class TabletopGymEnv(gymnasium.Env):
    """The CALVIN-like tabletop (:class:`nlgoals_rs.TabletopEnv`) as a Gymnasium env.

    Actions are CALVIN's relative actions, ``Box(-1, 1, (7,), float64)``: TCP translation and Euler
    deltas (scaled by 2 cm / 0.05 rad per step) and the gripper (> 0 opens). Observations are
    ``Dict(robot_obs=(15,) float64, scene_obs=(24,) float64)``, plus with ``cameras=True``
    ``rgb_static`` (200, 200, 3) uint8, ``depth_static`` (200, 200) float32, ``rgb_gripper``
    (84, 84, 3) uint8 and ``depth_gripper`` (84, 84) float32.

    ``task`` (one of :func:`nlgoals_rs.tabletop_tasks`) makes the reward 1 and ends the episode
    (``terminated``) at the first step after which the oracle reports the task done since the
    reset; otherwise the reward is 0 and episodes end only by the time limit (240 steps when made
    through ``gymnasium.make``). With a task and ``task_start=True`` resets make a start its
    scripted expert can work from (``TabletopEnv.reset_for_task``: e.g. the LED on for
    ``turn_off_led``). ``reset(options={"robot_obs": ..., "scene_obs": ...})`` starts from CALVIN
    state vectors instead. ``info["completed_tasks"]`` lists every task done since the reset.
    ``render_mode="rgb_array"`` renders the static camera.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task: str | None = None,
        cameras: bool = False,
        render_mode: str | None = None,
        task_start: bool = True,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if task is not None and task not in nlgoals_rs.tabletop_tasks():
            raise ValueError(f"task: unknown task {task!r}; see nlgoals_rs.tabletop_tasks()")
        self.task = task
        self.task_start = task_start
        self.render_mode = render_mode
        self.native = nlgoals_rs.TabletopEnv(cameras=cameras)
        obs = self.native.observation()
        inf = np.inf
        fields: dict[str, spaces.Space[Any]] = {
            "robot_obs": spaces.Box(-inf, inf, obs["robot_obs"].shape, np.float64),
            "scene_obs": spaces.Box(-inf, inf, obs["scene_obs"].shape, np.float64),
        }
        if cameras:
            for name in ("rgb_static", "rgb_gripper"):
                fields[name] = spaces.Box(0, 255, obs[name].shape, np.uint8)
            for name, far in TABLETOP_DEPTH_FAR.items():
                fields[name] = spaces.Box(0.0, far, obs[name].shape, np.float32)
        self.observation_space = spaces.Dict(fields)
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float64)
        self._start: nlgoals_rs.TabletopSnapshot | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        if "robot_obs" in options or "scene_obs" in options:
            if "robot_obs" not in options or "scene_obs" not in options:
                raise ValueError("options: give both robot_obs and scene_obs to start from a state")
            obs = self.native.reset_to_state(options["robot_obs"], options["scene_obs"])
        else:
            # Without a seed the start comes from gymnasium's own stream, so it follows `reset(seed=...)`.
            start_seed = seed if seed is not None else int(self.np_random.integers(2**63))
            if self.task is not None and self.task_start:
                obs = self.native.reset_for_task(self.task, start_seed)
            else:
                obs = self.native.reset(start_seed)
        self._start = self.native.snapshot()
        return obs, {}

    def step(self, action):
        if self._start is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        obs = self.native.step(np.asarray(action, dtype=np.float64))
        completed = self.native.completed_tasks(self._start)
        terminated = self.task is not None and self.task in completed
        return obs, 1.0 if terminated else 0.0, terminated, False, {"completed_tasks": completed}

    def expert_action(self) -> np.ndarray | None:
        """The scripted expert's next action for ``task`` (see ``TabletopEnv.expert_action``)."""
        if self.task is None:
            raise ValueError("expert_action: this env was made without a task")
        if self._start is None:
            raise gymnasium.error.ResetNeeded("call reset() before expert_action()")
        return self.native.expert_action(self.task)

    def render(self):
        if self.render_mode == "rgb_array":
            return self.native.render_cameras()["rgb_static"]
        return None


def register_all() -> None:
    """Register ``nlgoals/<level id>`` for every level and ``nlgoals/Tabletop-v0`` (idempotent)."""
    for level_id in nlgoals_rs.level_ids():
        gym_id = f"{NAMESPACE}/{level_id}"
        if gym_id not in gymnasium.registry:
            gymnasium.register(id=gym_id, entry_point=f"{__name__}:BabyAIEnv", kwargs={"level_id": level_id})
    if TABLETOP_ID not in gymnasium.registry:
        gymnasium.register(
            id=TABLETOP_ID,
            entry_point=f"{__name__}:TabletopGymEnv",
            max_episode_steps=TABLETOP_MAX_EPISODE_STEPS,
        )
