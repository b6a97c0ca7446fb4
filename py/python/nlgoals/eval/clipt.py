"""CLIPT sanity checks (thesis §4.2.2, Table 4.3, Fig 4.2; spec §1.6).

Embeddings of a random sample of held-out (trajectory, instruction) pairs are compared: the
similarity matrix is texts x trajectories (cosine); top-k accuracy is the share of texts whose own
trajectory is among the k most similar. The sample is drawn with a seed, unlike the reference.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional

from nlgoals.features import Features

TOP_K = (1, 3, 5, 10, 20, 50)


@torch.no_grad()
def embeddings(clipt, features: Features, ids: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """Normalised (visual, textual) trajectory embeddings of episodes ``ids``."""
    start, end, text = (features.torch(k, ids) for k in ("start", "end", "text"))
    v = functional.normalize(clipt.visual(start, end), dim=-1)
    t = functional.normalize(clipt.textual(text, start), dim=-1)
    return v, t


def sample_ids(features: Features, n: int = 256, seed: int = 0, split: str = "val") -> np.ndarray:
    """A seeded sample of ``n`` episodes of ``split`` (the dataset's held-out episodes)."""
    ids = features.ids(split)
    if len(ids) < n:
        raise ValueError(f"split {split!r} has {len(ids)} episodes, fewer than the sample of {n}")
    return np.sort(np.random.default_rng(seed).choice(ids, size=n, replace=False))


def similarity(clipt, features: Features, ids: np.ndarray) -> np.ndarray:
    """Texts x trajectories cosine similarity (rows: instructions)."""
    v, t = embeddings(clipt, features, ids)
    return (t @ v.T).numpy()


def top_k_accuracy(sim: np.ndarray, ks=TOP_K) -> dict[int, float]:
    """For each k, the share of rows i whose column i is among the row's k largest entries (a
    tie with the true entry counts against it, so constant rows score 1/n, not 1)."""
    diag = np.diag(sim)[:, None]
    rank = (sim > diag).sum(axis=1) + (sim == diag).sum(axis=1) - 1  # strictly better or tied others
    return {k: float((rank < k).mean()) for k in ks}


def task_top_k(sim: np.ndarray, tasks: np.ndarray, ks=TOP_K) -> dict[int, float]:
    """For each k, the share of rows (instructions) whose k most similar trajectories include one
    of the row's task: retrieval of the task rather than of the exact episode, which is what a
    goal needs when many held-out episodes share a task."""
    order = np.argsort(-sim, axis=1, kind="stable")
    same = tasks[order] == tasks[:, None]
    first = np.where(same.any(axis=1), same.argmax(axis=1), len(tasks))
    return {k: float((first < k).mean()) for k in ks}


def plot_similarity(sim: np.ndarray, path, title: str) -> None:
    """Fig 4.2-style heatmaps: the row-softmaxed probability and the similarity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prob = np.exp(sim - sim.max(axis=1, keepdims=True))
    prob /= prob.sum(axis=1, keepdims=True)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6))
    for ax, m, name, kw in (
        (axes[0], prob, "softmaxed probability", {"cmap": "Reds"}),
        (axes[1], sim, "cosine similarity", {"cmap": "Reds", "vmin": -1, "vmax": 1}),
    ):
        im = ax.imshow(m, **kw)
        ax.set_title(name)
        ax.set_xlabel("trajectory")
        ax.set_ylabel("instruction")
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def top_k_table(rows: dict[str, dict[int, float]], ks=TOP_K) -> str:
    """A markdown table: one row per variant, one column per k."""
    head = "| variant | " + " | ".join(f"top-{k}" for k in ks) + " |"
    sep = "|---|" + "---|" * len(ks)
    lines = [head, sep]
    for name, acc in rows.items():
        lines.append(f"| {name} | " + " | ".join(f"{acc[k]:.3f}" for k in ks) + " |")
    return "\n".join(lines)


#: Minigrid's index -> name tables for the goal-object labels of the UMAP plots.
OBJECT_TYPES = {5: "key", 6: "ball", 7: "box"}
COLORS = {0: "red", 1: "green", 2: "blue", 3: "purple", 4: "yellow", 5: "grey"}
_DIR_VEC = ((1, 0), (0, 1), (-1, 0), (0, -1))


def goal_objects(data, ids: np.ndarray) -> tuple[list[str], list[str]]:
    """The (type, colour) of the object each episode ends facing (its goal, for GoTo tasks)."""
    import nlgoals_rs

    ds = nlgoals_rs.Dataset(data)
    types, colors = [], []
    for i in ids:
        ep = ds[int(i)]
        x, y = (int(v) for v in ep["agent_pos"][-1])
        dx, dy = _DIR_VEC[int(ep["agent_dir"][-1])]
        t, c, _ = ep["grids"][-1][x + dx, y + dy]
        types.append(OBJECT_TYPES.get(int(t), "none"))
        colors.append(COLORS.get(int(c), "none") if int(t) in OBJECT_TYPES else "none")
    return types, colors


def plot_umap(visual: np.ndarray, textual: np.ndarray, labels: dict[str, list[str]], path, seed: int = 0) -> None:
    """Fig 4.5/4.6: UMAP fitted on the visual embeddings, textual ones mapped into the same plane;
    one column per modality, one row per labelling (goal colour, goal type)."""
    import matplotlib

    matplotlib.use("Agg")
    import inspect

    import matplotlib.pyplot as plt
    import umap

    kw = {"compatibility_layout": True} if "compatibility_layout" in inspect.signature(umap.UMAP).parameters else {}
    reducer = umap.UMAP(n_neighbors=15, min_dist=0.1, metric="cosine", random_state=seed, **kw)
    v2 = reducer.fit_transform(visual)
    t2 = reducer.transform(textual)
    fig, axes = plt.subplots(len(labels), 2, figsize=(10, 4.2 * len(labels)), squeeze=False)
    for row, (name, lab) in enumerate(labels.items()):
        lab = np.asarray(lab)
        for col, (pts, modality) in enumerate(((v2, "visual"), (t2, "textual"))):
            ax = axes[row][col]
            for value in sorted(set(lab)):
                m = lab == value
                # Objects' colours are drawn in their own colour (Minigrid's names are matplotlib's).
                color = value if name == "colour" and value in COLORS.values() else None
                ax.scatter(pts[m, 0], pts[m, 1], s=3, label=value, alpha=0.6, color=color)
            ax.set_title(f"{modality} trajectories, by goal {name}")
            ax.set_xticks([])
            ax.set_yticks([])
        axes[row][1].legend(markerscale=4, fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def task_classifier(clipt, features: Features, train_ids, val_ids, test_ids, *, seed: int = 0, epochs: int = 20):
    """Appendix A.3: a three-layer MLP trained to name the task from *visual* trajectory
    embeddings, then tested on visual and on textual ones. Returns accuracies per split/modality."""
    torch.manual_seed(seed)
    tasks = features.task
    num = int(tasks.max()) + 1
    u = features.start.shape[1]
    net = torch.nn.Sequential(
        torch.nn.Linear(u, 256), torch.nn.ReLU(), torch.nn.Linear(256, 256), torch.nn.ReLU(), torch.nn.Linear(256, num)
    )
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    v_train, _ = embeddings(clipt, features, train_ids)
    y_train = torch.from_numpy(tasks[train_ids])
    rng = np.random.default_rng(seed)
    for _ in range(epochs):
        order = rng.permutation(len(train_ids))
        for lo in range(0, len(order), 256):
            b = order[lo : lo + 256]
            loss = functional.cross_entropy(net(v_train[b]), y_train[b])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
    out = {}
    with torch.no_grad():
        for split, ids in (("val", val_ids), ("test", test_ids)):
            v, t = embeddings(clipt, features, ids)
            y = torch.from_numpy(tasks[ids])
            out[f"{split}_visual"] = float((net(v).argmax(-1) == y).float().mean())
            out[f"{split}_textual"] = float((net(t).argmax(-1) == y).float().mean())
    return out


def add_arguments(p) -> None:
    """``nlgoals eval-clipt`` flags."""
    p.add_argument("--data", required=True, help="the dataset CLIPT was trained on (held-out split is used)")
    p.add_argument("--clipt", required=True, help="a CLIPT checkpoint (clipt.pt)")
    p.add_argument("--out", required=True, help="directory for top_k.md, similarity.png (and umap.png)")
    p.add_argument("--mask", default="none", help="masking ablation: none, vis_end, txt_text, txt_context, second_half")
    p.add_argument("--sample", type=int, default=256, help="held-out pairs in the matrix (thesis 256)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--umap", action="store_true", help="also the UMAP plot of held-out GoTo episodes")
    p.add_argument("--task-classifier", action="store_true", help="also the appendix-A.3 task classifier")
    p.add_argument("--feature-cache", default=None, help="feature cache directory (default OUT/features)")
    p.set_defaults(run=_run)


def _run(args) -> int:
    from pathlib import Path

    from nlgoals.backbones import load_backbone
    from nlgoals.data import cached_features
    from nlgoals.train.clipt import load_clipt, split_ids

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model, ckpt = load_clipt(args.clipt)
    backbone = load_backbone(ckpt["backbone"])
    feats = cached_features(backbone, args.data, args.feature_cache or out / "features", frame_size=ckpt["frame_size"])
    model.set_mask(args.mask)
    sim = similarity(model, feats, sample_ids(feats, args.sample, seed=args.seed))
    table = top_k_table({f"{Path(args.clipt).parent.name} (mask {args.mask})": top_k_accuracy(sim)})
    (out / "top_k.md").write_text(table + "\n")
    plot_similarity(sim, out / "similarity.png", f"{args.clipt}: {args.sample} held-out pairs, mask {args.mask}")
    print(table)
    if args.umap:
        held = feats.ids("val")
        goto = held[np.isin(feats.task[held], range(6))][:6000]
        types, colors = goal_objects(args.data, goto)
        v, t = embeddings(model, feats, goto)
        plot_umap(v.numpy(), t.numpy(), {"colour": colors, "type": types}, out / "umap.png")
    if args.task_classifier:
        from nlgoals.train.clipt import config_from_dict

        train_ids, val_ids = split_ids(feats, config_from_dict(ckpt["config"]))
        acc = task_classifier(model, feats, train_ids, val_ids, feats.ids("val"))
        print("task classifier:", {k: round(v, 3) for k, v in acc.items()})
    return 0
