"""Gymnasium access to the levels: `BabyAIEnv`, and registration under our own namespace.

Every level id is registered as ``nlgoals/<id>``, e.g. ``gymnasium.make("nlgoals/BabyAI-GoToLocal-v0")``,
so it can sit beside Minigrid's own ``BabyAI-*`` ids. Observation and action spaces are Minigrid's:
``Dict(image=Box(0, 255, (V, V, 3), uint8), direction=Discrete(4), mission=<any string>)`` and
``Discrete(7)``. ``render_mode="rgb_array"`` renders Minigrid's full frame (tile 32, highlighted).
"""

from __future__ import annotations

import contextlib
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

import nlgoals_rs

NAMESPACE = "nlgoals"


class MissionSpace(spaces.Space[str]):
    """Any string, like Minigrid's ``BabyAIMissionSpace`` (missions are free Baby Language)."""

    def __init__(self) -> None:
        super().__init__(dtype=str)

    def sample(self, mask: Any = None, probability: Any = None) -> str:
        return "go"

    def contains(self, x: Any) -> bool:
        return isinstance(x, str)

    @property
    def is_np_flattenable(self) -> bool:
        return False

    def __repr__(self) -> str:
        return "MissionSpace()"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MissionSpace)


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
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.level_id = level_id
        self._kwargs = {
            "max_steps": max_steps,
            "agent_view_size": agent_view_size,
            "confound": confound,
            "decorrelate": decorrelate,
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
                "mission": MissionSpace(),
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


def register_all() -> None:
    """Register ``nlgoals/<level id>`` for every level (idempotent)."""
    for level_id in nlgoals_rs.level_ids():
        gym_id = f"{NAMESPACE}/{level_id}"
        if gym_id not in gymnasium.registry:
            gymnasium.register(id=gym_id, entry_point=f"{__name__}:BabyAIEnv", kwargs={"level_id": level_id})
