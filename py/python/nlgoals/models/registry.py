"""The policies evaluation loads, by checkpoint kind, and the interface it drives them through.

Every policy checkpoint is tagged with its kind (what trained it, on which world) and holds its
configuration, whose ``policy`` part is the network's ``PolicyConfig``. ``load_policy`` reads the
kind and builds the policy with that kind's builder; ``build_policy`` is the one place a CBC
policy is constructed, fresh for training or from a checkpoint."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Protocol

import torch

from nlgoals.checkpoint import read_kind
from nlgoals.config import from_dict
from nlgoals.models.policy import CBCPolicy, PolicyConfig


class Policy(Protocol):
    """What the evaluations drive a policy through, one step of a batch of envs at a time."""

    def reset(self, mask: torch.Tensor | None = None) -> None:
        """Forget the recurrent state: all of it, or the rows where ``mask`` (B,) is True."""

    def step(self, frame: torch.Tensor, proprio: torch.Tensor, spec: torch.Tensor):
        """The action distribution's parameters for one step of every env (state carried over)."""

    def act(self, out, generator: torch.Generator | None = None) -> torch.Tensor:
        """Actions drawn from ``step``'s output."""


#: Checkpoint kind -> what it holds.
POLICY_KINDS = {
    "rcbc-babyai": "RCBC on BabyAI demonstrations (reward-conditioned)",
    "gcbc-babyai": "GCBC on BabyAI demonstrations (CLIPT visual goals)",
    "gcbc-mm-babyai": "multimodal GCBC on BabyAI demonstrations (CLIPT visual or textual goals)",
    "gcbc-tabletop": "GCBC on tabletop play windows (DLML actor, CLIPT visual goals)",
}


def build_policy(config: PolicyConfig, state: dict | None = None) -> CBCPolicy:
    """A CBC policy of ``config``, with the weights ``state`` when given (else initialised from
    torch's current RNG state)."""
    policy = CBCPolicy(config)
    if state is not None:
        policy.load_state_dict(state)
    return policy


def _cbc_from_checkpoint(ckpt: dict) -> CBCPolicy:
    return build_policy(from_dict(PolicyConfig, ckpt["config"]["policy"]), ckpt["policy"])


#: Checkpoint kind -> how its policy is built from the checkpoint dict.
BUILDERS: dict[str, Callable[[dict], Policy]] = {kind: _cbc_from_checkpoint for kind in POLICY_KINDS}


def load_policy(path: str | os.PathLike, kinds=tuple(POLICY_KINDS), what: str = "policy checkpoint"):
    """(policy, raw checkpoint) of the policy checkpoint at ``path``, which must hold one of
    ``kinds``; errors name the file and say ``what`` was expected."""
    ckpt = read_kind(path, what, kinds)
    return BUILDERS[ckpt["kind"]](ckpt), ckpt
