"""Our tabletop policies behind CALVIN's model interface, for CALVIN's own ``evaluate_policy``.

CALVIN's evaluation calls ``model.reset()`` before each instruction and ``model.step(obs, goal)``
every step, where ``obs`` is its env's observation and ``goal`` the instruction CALVIN gives
(``val_annotations[task][0]``). :class:`CalvinModel` answers with a relative action, computed
exactly as ``nlgoals eval tabletop --chains`` computes it: the goal recomputed from the current
frame every ``reset_every`` steps of an instruction (and the GRU reset then), actions sampled from a
generator seeded once. So CALVIN's loop over our ``CalvinEnv`` and our evaluator with
``ChainEvalConfig(sequential=True)`` give the same chains. It duck-types CALVIN's
``CalvinBaseModel``, so nothing here imports CALVIN.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from nlgoals.data.tabletop import CAMERA
from nlgoals.eval.tabletop import Goals, PolicyDriver, load_evaluation_models


class CalvinModel:
    """A tabletop checkpoint as a CALVIN model: ``reset()`` and ``step(obs, goal) -> (7,)``.

    ``instructions`` maps the sentence CALVIN gives to the one the policy is told (default: CALVIN's
    sentence itself); ``seed`` seeds the action sampler, as ``ChainEvalConfig.seed`` does."""

    def __init__(
        self,
        checkpoint: str | os.PathLike,
        *,
        seed: int = 0,
        reset_every: int = 28,
        instructions: Mapping[str, str] | None = None,
        device: str = "cpu",
    ) -> None:
        policy, config, clipt, backbone, backbone_size, normaliser = load_evaluation_models(checkpoint, device=device)
        goals = Goals(clipt, backbone, "textual", config.policy.spec_dim, seed)
        self.driver = PolicyDriver(policy, goals, normaliser, (config.frame_size, backbone_size), 1, seed=seed)
        self.reset_every = reset_every
        self.instructions = dict(instructions or {})
        self.clock = 0
        policy.eval()
        policy.reset()

    def reset(self) -> None:
        """A new instruction begins: the next step resets the GRU and recomputes the goal."""
        self.clock = 0

    def step(self, obs: Mapping[str, Any], goal: str) -> np.ndarray:
        """The relative action (7,) for CALVIN's observation ``obs`` and instruction ``goal``."""
        frame = obs["rgb_obs"].get(CAMERA)
        if frame is None:
            raise ValueError(f"obs['rgb_obs'] has no {CAMERA!r}: build the env with the static camera")
        frames = np.asarray(frame)[None]
        robot = np.asarray(obs["robot_obs"], np.float64)[None]
        if self.clock == 0 or (self.reset_every > 0 and self.clock % self.reset_every == 0):
            text = self.instructions.get(goal, goal)
            self.driver.refresh(np.ones(1, bool), frames, [text], None, np.zeros(1, np.int64))
        action = self.driver.act(frames, robot)
        self.driver.sent[:] = action
        self.clock += 1
        return action[0]
