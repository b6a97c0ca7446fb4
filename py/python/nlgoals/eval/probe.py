"""Perception probes: can the agent's cell and the objects' cells be read linearly from what a
policy's encoder computes on held-out frames? What the encoder cannot localise, no conditioning can
steer toward (``shared`` finding: the thesis network at CPU scale tracked the agent, not the key).

Ridge regression from the encoder's spatial-softmax keypoints and from its output features (what
the GRU sees) to the (x, y) cell of: the agent; the episode's goal object (the cell it ends facing);
the one object of the confound's type and the one object of its colour (frames with exactly one).
Fit on 70% of the episodes, scored on the rest: R^2 per coordinate and the fraction of frames whose
rounded prediction is the exact cell.
"""

from __future__ import annotations

import numpy as np
import torch

import nlgoals_rs
from nlgoals.eval.gmg import STEPS_XY, LoadedPolicy, _index, _pairs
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


@torch.no_grad()
def perception_probe(loaded: LoadedPolicy, data: str, confound, *, episodes: int = 600, seed: int = 0) -> dict:
    """``{target: {"keypoints": ridge_probe, "features": ridge_probe}}`` for the targets agent,
    goal, and the confound pair's type and colour, on the val split of ``data``."""
    pairs = _pairs(confound)
    ds = nlgoals_rs.Dataset(data).filter(split="val")
    n = min(episodes, len(ds))
    cfg = loaded.config
    batch = ds.batch(np.arange(n, dtype=np.int64), tile_size=cfg.tile_size, convention="states")
    frames = torch.from_numpy(batch["frames"]).permute(0, 1, 4, 2, 3)
    lens = batch["length"]
    if loaded.reward:
        final = torch.from_numpy(batch["rewards"]).gather(1, torch.from_numpy(lens - 1)[:, None].long())[:, 0]
        spec = rcbc_spec(final, torch.from_numpy(batch["task"]), len(loaded.tasks))
    else:
        size = loaded.backbone_tile
        ends = ds.batch(np.arange(n, dtype=np.int64), tile_size=size, frames="first_last")
        fl = torch.from_numpy(ends["frames"]).permute(0, 1, 4, 2, 3)
        feats = loaded.backbone.encode_images(fl.reshape(-1, *fl.shape[2:])).reshape(n, 2, -1)
        spec = loaded.clipt.visual(feats[:, 0], feats[:, 1])
    rows, targets = [], {"agent": [], "goal": [], "type": [], "colour": []}
    t_idx = _index("type", pairs[0][0])
    c_idx = _index("colour", pairs[0][1])
    for i in range(n):
        ep = ds[i]
        k = int(lens[i])
        grid = ep["grids"][0]
        x, y = (int(v) for v in ep["agent_pos"][-1])
        d = int(ep["agent_dir"][-1])
        goal = (x + STEPS_XY[d][0], y + STEPS_XY[d][1])
        objs = np.isin(grid[..., 0], (5, 6, 7))
        of_type = np.argwhere(objs & (grid[..., 0] == t_idx))
        of_colour = np.argwhere(objs & (grid[..., 1] == c_idx))
        for s in range(k):
            rows.append((i, s))
            targets["agent"].append(ep["agent_pos"][s])
            targets["goal"].append(goal)
            targets["type"].append(of_type[0] if len(of_type) == 1 else (np.nan, np.nan))
            targets["colour"].append(of_colour[0] if len(of_colour) == 1 else (np.nan, np.nan))
    ep_idx = np.array([r[0] for r in rows])
    step_idx = np.array([r[1] for r in rows])
    x = frames[torch.from_numpy(ep_idx), torch.from_numpy(step_idx)]
    out = {"keypoints": [], "features": []}
    loaded.policy.eval()
    for lo in range(0, len(x), 512):
        p = loaded.policy.perceive(x[lo : lo + 512], spec[torch.from_numpy(ep_idx[lo : lo + 512])])
        for key in out:
            out[key].append(p[key].float().numpy())
    feats_by = {k: np.concatenate(v) for k, v in out.items()}
    train = np.random.default_rng(seed).random(n) < 0.7
    train_rows = train[ep_idx]
    result = {}
    names = {"agent": "agent", "goal": "goal", "type": pairs[0][0], "colour": pairs[0][1]}
    for target, values in targets.items():
        y = np.asarray(values, dtype=np.float64)
        ok = ~np.isnan(y).any(1)
        result[names[target]] = {key: ridge_probe(f[ok], y[ok], train_rows[ok]) for key, f in feats_by.items()}
    return result
