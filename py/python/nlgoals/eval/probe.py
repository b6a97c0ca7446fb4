"""Perception probes: can the agent's cell and the objects' cells be read linearly from what a
policy's encoder computes, told its goal? What the encoder cannot localise, no conditioning can
steer toward (``shared`` finding: the thesis network at CPU scale tracked the agent, not the key).

Ridge regression from the encoder's spatial-softmax keypoints and from its output features (what
the GRU sees) to (x, y) cells, fit on 70% of the episodes and scored on the rest: R^2 per
coordinate and the fraction of frames whose rounded prediction is the exact cell. Two sets of
frames:

- ``training data``: the dataset's held-out episodes, each told its own goal; targets: the agent
  and the goal object (the cell the episode ends facing);
- ``decorrelated``: the bot's trajectories in the GMG test's env, told its goal ("go to the key");
  targets: the agent, the goal object (the key) and the confound's object (the red distractor, in
  frames with exactly one). Where the encoder under the key's goal localises the red object
  better than the key, it follows the colour, not the type.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

import nlgoals_rs
from nlgoals.eval.confound import OBJECTS, Confound
from nlgoals.eval.gmg import CONFOUND, STEPS_XY, GMGEvalConfig, LoadedPolicy, Scorer, bot_goals
from nlgoals.models import rcbc_spec


def ridge_probe(x: np.ndarray, y: np.ndarray, train: np.ndarray, alpha: float = 1e-2) -> dict:
    """Fit ``y`` (N, 2) from ``x`` (N, F) on rows ``train`` (bool), score on the others."""
    mu, sd = x[train].mean(0), x[train].std(0) + 1e-6
    z = (x - mu) / sd
    z = np.concatenate([z, np.ones((len(z), 1))], 1)
    a = z[train]
    w = np.linalg.solve(a.T @ a + alpha * len(a) * np.eye(a.shape[1]), a.T @ y[train])
    pred, test = z[~train] @ w, y[~train]
    ss_res = ((pred - test) ** 2).sum(0)
    ss_tot = ((test - test.mean(0)) ** 2).sum(0) + 1e-12
    return {
        "r2": [float(v) for v in 1 - ss_res / ss_tot],
        "cell": float((np.rint(pred) == test).all(1).mean()),
        "frames": len(test),
    }


@dataclass
class ProbeFrames:
    """Frames to probe, each with its episode, the spec the policy is told, and the target cells
    (NaN where a target is undefined in that frame)."""

    frames: torch.Tensor
    spec: torch.Tensor
    episode: np.ndarray
    targets: dict[str, np.ndarray]


def _front(pos, direction) -> tuple[int, int]:
    x, y = (int(v) for v in pos)
    return x + STEPS_XY[int(direction)][0], y + STEPS_XY[int(direction)][1]


@torch.no_grad()
def _visual_goals(loaded: LoadedPolicy, first: torch.Tensor, last: torch.Tensor) -> torch.Tensor:
    """CLIPT's visual goals of (first, last) uint8 frames at the backbone's resolution."""
    return loaded.clipt.visual(loaded.backbone.encode_images(first), loaded.backbone.encode_images(last))


def dataset_frames(loaded: LoadedPolicy, data: str, episodes: int) -> ProbeFrames:
    """The first ``episodes`` held-out episodes of ``data``, every state before success."""
    ds = nlgoals_rs.Dataset(data).filter(split="val")
    n = min(episodes, len(ds))
    ids = np.arange(n, dtype=np.int64)
    batch = ds.batch(ids, tile_size=loaded.config.tile_size, convention="states")
    frames = torch.from_numpy(batch["frames"]).permute(0, 1, 4, 2, 3)
    lens = batch["length"]
    if loaded.reward:
        final = torch.from_numpy(batch["rewards"]).gather(1, torch.from_numpy(lens - 1)[:, None].long())[:, 0]
        spec = rcbc_spec(final, torch.from_numpy(batch["task"]), len(loaded.tasks))
    else:
        fl = torch.from_numpy(ds.batch(ids, tile_size=loaded.backbone_tile, frames="first_last")["frames"])
        fl = fl.permute(0, 1, 4, 2, 3)
        spec = _visual_goals(loaded, fl[:, 0], fl[:, 1])
    ep, step, agent, goal = [], [], [], []
    for i in range(n):
        e = ds[i]
        target = _front(e["agent_pos"][-1], e["agent_dir"][-1])
        for s in range(int(lens[i])):
            ep.append(i)
            step.append(s)
            agent.append(e["agent_pos"][s])
            goal.append(target)
    ep_a = np.asarray(ep)
    x = frames[torch.from_numpy(ep_a), torch.from_numpy(np.asarray(step))]
    targets = {"agent": np.asarray(agent, np.float64), "goal": np.asarray(goal, np.float64)}
    return ProbeFrames(x, spec[torch.from_numpy(ep_a)], ep_a, targets)


def env_frames(loaded: LoadedPolicy, config: GMGEvalConfig, episodes: int) -> ProbeFrames:
    """The bot's trajectories in ``config``'s env (``episodes`` of its rollout seeds), each state
    before success, the policy told the level's own goal."""
    cfg = dataclasses.replace(config, num_rollouts=episodes)
    seeds, goal_frames, _ = bot_goals(cfg, loaded.backbone_tile)
    declared = Confound(cfg.confound)
    scorer = Scorer(cfg.level, declared)
    acts, lens, ok, _ = nlgoals_rs.solve_seeds(
        cfg.level,
        seeds,
        confound=list(declared.pairs),
        decorrelate=not cfg.confounded,
        decorrelation=cfg.decorrelation,
    )
    if not ok.all():
        raise RuntimeError(f"the bot failed on {int((~ok).sum())} of the probe's seeds of {cfg.level}")
    tile, ends = loaded.config.tile_size, np.cumsum(lens)
    frames, firsts, ep, agent, goal, confound = [], [], [], [], [], []
    for i, seed in enumerate(seeds):
        env = nlgoals_rs.make(
            cfg.level,
            seed=seed,
            confound=list(declared.pairs),
            decorrelate=not cfg.confounded,
            decorrelation=cfg.decorrelation,
        )
        grid = env.grid_encoding()
        cells = np.argwhere(np.isin(grid[..., 0], OBJECTS))
        cats = scorer.categories(grid[cells[:, 0], cells[:, 1]], cells)
        witness = cells[cats == CONFOUND]
        plan = acts[ends[i] - lens[i] : ends[i]]
        firsts.append(env.render(tile_size=loaded.backbone_tile, highlight=False))
        for a in plan:
            frames.append(env.render(tile_size=tile, highlight=False))
            ep.append(i)
            agent.append(env.agent_pos)
            confound.append(witness[0] if len(witness) == 1 else (np.nan, np.nan))
            env.step(int(a))
        target = _front(env.agent_pos, env.agent_dir)
        goal += [target] * len(plan)
    ep_a = np.asarray(ep)
    if loaded.reward:
        spec = rcbc_spec(
            torch.ones(len(seeds)), torch.full((len(seeds),), loaded.tasks.index(cfg.level)), len(loaded.tasks)
        )
    else:
        first = torch.from_numpy(np.stack(firsts)).permute(0, 3, 1, 2)
        spec = _visual_goals(loaded, first, torch.from_numpy(goal_frames).permute(0, 3, 1, 2))
    targets = {
        "agent": np.asarray(agent, np.float64),
        "goal": np.asarray(goal, np.float64),
        "confound": np.asarray(confound, np.float64),
    }
    x = torch.from_numpy(np.stack(frames)).permute(0, 3, 1, 2)
    return ProbeFrames(x, spec[torch.from_numpy(ep_a)], ep_a, targets)


@torch.no_grad()
def fit(loaded: LoadedPolicy, pf: ProbeFrames, seed: int = 0) -> dict:
    """``{target: {"keypoints": ridge_probe, "features": ridge_probe}}`` on ``pf``."""
    out = {"keypoints": [], "features": []}
    loaded.policy.eval()
    for lo in range(0, len(pf.frames), 512):
        p = loaded.policy.perceive(pf.frames[lo : lo + 512], pf.spec[lo : lo + 512])
        for key in out:
            out[key].append(p[key].float().numpy())
    feats = {k: np.concatenate(v) for k, v in out.items()}
    train = (np.random.default_rng(seed).random(int(pf.episode.max()) + 1) < 0.7)[pf.episode]
    result = {}
    for target, y in pf.targets.items():
        ok = ~np.isnan(y).any(1)
        result[target] = {key: ridge_probe(f[ok], y[ok], train[ok]) for key, f in feats.items()}
    return result


def perception_probe(loaded: LoadedPolicy, data: str, decorrelated: GMGEvalConfig, *, episodes: int = 600) -> dict:
    """Both probes (see the module doc): ``{"training data": ..., "decorrelated": ...}``."""
    return {
        "training data": fit(loaded, dataset_frames(loaded, data, episodes)),
        "decorrelated": fit(loaded, env_frames(loaded, decorrelated, episodes)),
    }
