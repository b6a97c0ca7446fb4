"""Run Minigrid's own BabyAI bot as the reference for ours: one episode at a time, with its
failures (assertions, exceptions, endless replanning) reported instead of raised or hung."""

from __future__ import annotations

import contextlib
import io
import signal
from dataclasses import dataclass, field

import gymnasium as gym
import minigrid  # noqa: F401  (registers the BabyAI ids)
from minigrid.utils.baby_ai_bot import BabyAIBot, DisappearedBoxError


class _HangError(Exception):
    pass


@dataclass
class Episode:
    """One bot-driven episode: what was done and how it ended."""

    actions: list[int] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminated: bool = False
    truncated: bool = False
    #: None if the episode ended normally, else the bot's failure: "assertion", "disappeared_box",
    #: "type_error" (no drop position), "hang" (replan did not return in time).
    failure: str | None = None

    @property
    def success(self) -> bool:
        return self.terminated and bool(self.rewards) and self.rewards[-1] > 0


def minigrid_env(level_id):
    return gym.make(level_id).unwrapped


def quiet_reset(env, seed):
    # Minigrid prints a line for every rejected generation attempt.
    with contextlib.redirect_stdout(io.StringIO()):
        return env.reset(seed=seed)


def _on_alarm(signum, frame):
    raise _HangError


def replan_or_failure(bot: BabyAIBot, action_taken=None, replan_seconds: float = 3.0):
    """`(action, None)`, or `(None, failure)` where Minigrid's bot crashes or does not return within
    `replan_seconds` of this process' CPU time (an endless loop, spec §7.7; real replans take
    milliseconds, the slowest seen 0.03 s). CPU time, not wall-clock time, so that a loaded
    machine cannot turn a slow replan into a false "hang"."""
    old = signal.signal(signal.SIGPROF, _on_alarm)
    signal.setitimer(signal.ITIMER_PROF, replan_seconds)
    try:
        return bot.replan(action_taken), None
    except _HangError:
        return None, "hang"
    except DisappearedBoxError:
        return None, "disappeared_box"
    except AssertionError:
        return None, "assertion"
    except TypeError:  # GoNextTo(None) when no drop position exists
        return None, "type_error"
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)


def run_bot(env) -> Episode:
    """Drive `env` (just reset) with Minigrid's bot until the episode ends or the bot fails."""
    ep = Episode()
    bot = BabyAIBot(env)
    while True:
        a, ep.failure = replan_or_failure(bot)
        if ep.failure is not None:
            return ep
        _, r, te, tr, _ = env.step(a)
        ep.actions.append(int(a))
        ep.rewards.append(float(r))
        if te or tr:
            ep.terminated, ep.truncated = bool(te), bool(tr)
            return ep
