"""``nlgoals eval tabletop``: the thesis' CALVIN evaluation of a GCBC policy (§4.1.3, spec §4.3)
and CALVIN's long-horizon 5-task chains (spec §4.4).

Single-task protocol: for every task, N start states from held-out language windows of that task;
the env is reset to the window's first state (robot included: the reference's "suggestive
start"); the policy is conditioned on the task's held-out instruction (textual), on the window's
last frame (visual) or on a random vector (the control); it acts for at most ``max_steps`` steps
and the oracle, checked after every step against the start, decides success. The GRU state is
reset every ``reset_every`` steps (0: never, the thesis' "NCR"), and each reset recomputes the
goal with the current frame as its start (the reference's context refresh).

Rollouts of all tasks run together in one ``TabletopVecEnv`` (stepped on every core with the GIL
released), the policy batched over them; action samples come from a seeded generator, so an
evaluation is reproducible.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

import nlgoals_rs
from nlgoals.data.tabletop import CAMERA, SPLITS, ProprioNormaliser, open_dataset, resize
from nlgoals.eval.phrasings import PHRASINGS

MODALITIES = ("textual", "visual", "random")


@dataclass
class TabletopProtocol:
    """How the single-task evaluation rolls out: how many starts, how long, its resets (what an
    experiment's ``eval`` holds; the data, goals and CLIPT are ``TabletopEvalConfig``'s)."""

    #: Rollouts per task (thesis: 100), from as many held-out windows; a task with fewer windows
    #: repeats them in turn.
    num_rollouts: int = 100
    max_steps: int = 240
    #: Reset the GRU (and refresh the goal's context) every this many steps; 0 never (NCR).
    reset_every: int = 28
    split: str = "val"
    #: Evaluate only these tasks (None: all 34).
    tasks: list | None = None
    #: Rollouts stepped together (0: all at once).
    num_envs: int = 0
    seed: int = 0
    #: Env threads (0: every core).
    threads: int = 0


@dataclass(kw_only=True)
class TabletopEvalConfig(TabletopProtocol):
    """One single-task evaluation: the protocol, the starts' dataset and what makes the goals."""

    #: Language dataset (``gen-dataset --preset tabletop-lang``, or a CALVIN directory: its
    #: ``auto_lang_ann`` windows) whose windows give the starts.
    data: str
    modality: str = "textual"
    #: Another CLIPT checkpoint to make the goals (the thesis' CLIPT-1P textual row); None: the policy's.
    clipt: str | None = None
    #: Textual goals' instructions: "held_out" (each task's held-out one, the thesis'), "unseen"
    #: (that one in words no training instruction uses) or "held_out_words:PART" (the declared word
    #: split's held-out words for PART, or "all"; ``nlgoals.eval.phrasings``).
    phrasing: str = "held_out"


class Goals:
    """What conditions the policy: per (env row, task) a goal, recomputed from the current frame's
    features at every (re)set."""

    def __init__(self, clipt, backbone, modality: str, dim: int, seed: int):
        if modality not in MODALITIES:
            raise ValueError(f"modality must be one of {MODALITIES}, got {modality!r}")
        self.clipt, self.backbone, self.modality, self.dim, self.seed = clipt, backbone, modality, dim, seed
        self.text_cache: dict[str, torch.Tensor] = {}

    @torch.no_grad()
    def text(self, instructions: list[str]) -> torch.Tensor:
        """Backbone text features, each distinct string encoded once."""
        new = sorted({t for t in instructions if t not in self.text_cache})
        if new:
            for t, f in zip(new, self.backbone.encode_text(new), strict=True):
                self.text_cache[t] = f
        return torch.stack([self.text_cache[t] for t in instructions])

    @torch.no_grad()
    def spec(self, now: torch.Tensor, instructions: list[str], goal_feats, rows: np.ndarray) -> torch.Tensor:
        """(k, d) goals for the envs ``rows`` from their current frames' backbone features ``now``
        (random goals: a fixed standard-normal vector per row of the whole evaluation)."""
        if self.modality == "textual":
            return self.clipt.textual(self.text(instructions).to(now.device), now)
        if self.modality == "visual":
            return self.clipt.visual(now, goal_feats)
        vecs = [
            torch.randn(self.dim, generator=torch.Generator().manual_seed(self.seed * 1_000_003 + int(r))) for r in rows
        ]
        return torch.stack(vecs).to(now.device)


class PolicyDriver:
    """A tabletop policy acting in ``n`` envs: each env's goal recomputed from its current frame at
    every (re)set, actions sampled from one seeded generator, the gripper binarised as CALVIN's
    wrapper does. The batched rollouts and CALVIN's one-env model interface
    (``nlgoals.eval.calvin.CalvinModel``) both act through it, so they compute the same actions."""

    def __init__(
        self,
        policy,
        goals: Goals,
        normaliser: ProprioNormaliser,
        frame_sizes: tuple[int, int],
        n: int,
        *,
        seed: int = 0,
    ):
        self.policy, self.goals, self.normaliser = policy, goals, normaliser
        self.policy_size, self.backbone_size = frame_sizes
        params = list(policy.parameters()) if hasattr(policy, "parameters") else []
        self.device = params[0].device if params else torch.device("cpu")
        self.spec = torch.zeros(n, goals.dim, device=self.device)
        self.generator = torch.Generator(self.device).manual_seed(seed)
        #: The last actions sent to the envs (n, 7).
        self.sent = np.zeros((n, 7))
        self.sent[:, 6] = 1.0

    @torch.no_grad()
    def refresh(self, mask: np.ndarray, frames: np.ndarray, texts: list[str], goal_feats, rows: np.ndarray) -> None:
        """Reset the policy's state in the envs of ``mask`` and recompute their goals from their
        current ``frames`` (all envs'), ``texts`` (theirs) and, for visual goals, ``goal_feats``
        (all envs'); ``rows`` are their indices in the whole evaluation (random goals' seeds)."""
        picked = np.flatnonzero(mask)
        self.policy.reset(torch.from_numpy(mask).to(self.device))
        now = resize(frames[picked], self.backbone_size).to(self.device).permute(0, 3, 1, 2)
        now = self.goals.backbone.encode_images(now)
        g = None if goal_feats is None else goal_feats[torch.from_numpy(picked).to(goal_feats.device)]
        spec = self.goals.spec(now, texts, g, rows).to(self.spec.dtype)
        self.spec[torch.from_numpy(picked).to(self.device)] = spec

    @torch.no_grad()
    def act(self, frames: np.ndarray, robot_obs: np.ndarray) -> np.ndarray:
        """(n, 7) relative actions for the envs' current frames and ``robot_obs``, gripper -1 or 1."""
        x = resize(frames, self.policy_size).to(self.device).permute(0, 3, 1, 2)
        proprio = torch.from_numpy(self.normaliser(robot_obs)).to(self.device)
        out = self.policy.step(x, proprio, self.spec)
        actions = self.policy.act(out, generator=self.generator).double().cpu().numpy()
        actions[:, 6] = np.where(actions[:, 6] > 0, 1.0, -1.0)  # CALVIN's wrapper binarises the gripper
        return actions


@torch.no_grad()
def run_rollouts(
    policy,
    goals: Goals,
    normaliser: ProprioNormaliser,
    frame_sizes: tuple[int, int],
    robot_obs: np.ndarray,
    scene_obs: np.ndarray,
    plans: list[list[str]],
    *,
    max_steps: int,
    reset_every: int,
    goal_feats: torch.Tensor | None = None,
    seed: int = 0,
    first_row: int = 0,
    threads: int = 0,
    progress: bool = False,
    instruction=None,
    driver: PolicyDriver | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run env ``i`` from (``robot_obs[i]``, ``scene_obs[i]``) through the tasks ``plans[i]`` in
    order, at most ``max_steps`` steps each, with no reset between them (CALVIN's chains; a plan
    of one task is the single-task protocol). A failed task ends its env's run. Returns the tasks
    completed per env (n,) and the steps each completed task took (n, max plan length; -1 none).
    ``first_row`` is env 0's index in the whole evaluation: a random goal is fixed per such index.
    ``instruction`` maps (task, rollout index) to the instruction of its textual goal (default: the
    held-out one). ``driver``: act through this one (its generator and last actions carry over
    from earlier calls) instead of a fresh one seeded with ``seed``."""
    from nlgoals.eval.phrasings import held_out_instruction

    instruction = instruction or held_out_instruction
    n = len(plans)
    if driver is None:
        driver = PolicyDriver(policy, goals, normaliser, frame_sizes, n, seed=seed)
    elif driver.spec.shape[0] != n:
        raise ValueError(f"driver: made for {driver.spec.shape[0]} envs, given {n} plans")
    vec = nlgoals_rs.TabletopVecEnv(n, cameras=True, threads=threads)
    obs = vec.reset_to_state(np.ascontiguousarray(robot_obs, np.float64), np.ascontiguousarray(scene_obs, np.float64))
    since = vec.snapshots()
    stage = np.zeros(n, np.int64)  # index of the task in progress
    clock = np.zeros(n, np.int64)  # steps into it
    active = np.ones(n, bool)
    took = np.full((n, max(len(p) for p in plans)), -1, np.int64)
    policy.eval()
    policy.reset()
    hold = np.zeros(7)
    total = max_steps * took.shape[1]
    bar = tqdm(total=total, desc="rollouts", disable=not progress, leave=False)
    for _ in range(total):
        refresh = active & ((clock == 0) | ((reset_every > 0) & (clock % max(reset_every, 1) == 0)))
        if refresh.any():
            rows = np.flatnonzero(refresh)
            texts = [instruction(plans[r][stage[r]], int(r + first_row)) for r in rows]
            driver.refresh(refresh, obs[CAMERA], texts, goal_feats, rows + first_row)
        actions = driver.act(obs[CAMERA], obs["robot_obs"])
        hold[6] = 1.0
        actions[~active] = hold  # finished envs stand still
        driver.sent[active] = actions[active]
        obs = vec.step(actions, "relative")
        clock += active
        done = vec.completed_tasks(since)
        for r in np.flatnonzero(active):
            if plans[r][stage[r]] in done[r]:
                took[r, stage[r]] = clock[r]
                stage[r] += 1
                clock[r] = 0
                if stage[r] == len(plans[r]):
                    active[r] = False
            elif clock[r] >= max_steps:
                active[r] = False
        restarted = np.flatnonzero(active & (clock == 0))
        if len(restarted):
            snaps = vec.snapshots()  # the next task is judged from where the last one ended
            for r in restarted:
                since[r] = snaps[r]
        bar.update(1)
        if not active.any():
            break
    bar.close()
    return stage, took


def start_windows(ds, tasks: list[str], n: int, split: str) -> dict[str, list[int]]:
    """Per task, ``n`` episodes of ``split`` that are windows of it: the first ``n`` in dataset
    order, or all of them repeated in turn when there are fewer (each repeat draws its own
    actions); none when the split has no window of the task."""
    info = ds.info()
    names = ds.tasks
    picked = {}
    for task in tasks:
        if task not in names:
            raise ValueError(f"task {task!r} is not in the dataset's tasks {names}")
        ids = np.flatnonzero((info["split"] == SPLITS[split]) & (info["task"] == names.index(task)))
        picked[task] = ids[np.arange(n) % len(ids)].tolist() if len(ids) else []
    return picked


def summary(rates: dict[str, float]) -> dict[str, float]:
    """Thesis Table 4.4's statistics across tasks: mean, median, min, max, standard error."""
    a = np.asarray(list(rates.values()), float)
    se = float(a.std(ddof=1) / np.sqrt(len(a))) if len(a) > 1 else float("nan")
    return {
        "mean": float(a.mean()),
        "median": float(np.median(a)),
        "min": float(a.min()),
        "max": float(a.max()),
        "std_err": se,
        "tasks": len(a),
    }


def load_evaluation_models(ckpt_path, clipt_path: str | None = None, device: str = "auto"):
    """(policy, its config, CLIPT, backbone, backbone frame size, proprio normaliser) of a
    tabletop checkpoint, on ``device``; CLIPT (and its backbone) from ``clipt_path`` instead when
    given."""
    from nlgoals.backbones import load_backbone
    from nlgoals.train.clipt import clipt_from_checkpoint, load_clipt
    from nlgoals.train.tabletop import load_tabletop_policy, resolve_device

    policy, config, ckpt = load_tabletop_policy(ckpt_path)
    device = resolve_device(device)
    policy.vision.use_channels_last(device.type == "cpu")
    policy.to(device)
    if clipt_path is not None:
        clipt, clipt_ckpt = load_clipt(clipt_path)
    else:
        clipt_ckpt = ckpt["clipt"]
        clipt = clipt_from_checkpoint(clipt_ckpt)
    backbone = load_backbone(clipt_ckpt["backbone"]).to(device)
    clipt.to(device)
    stats = ckpt["proprio_stats"]
    return (
        policy,
        config,
        clipt,
        backbone,
        int(clipt_ckpt["frame_size"]),
        ProprioNormaliser(stats["mean"], stats["std"]),
    )


def evaluate_tabletop(ckpt_path, config: TabletopEvalConfig, path=None, *, progress: bool = True) -> dict:
    """Success per task and its summary; written as JSON to ``path`` (reused if it exists with the
    same configuration)."""
    if path is not None and Path(path).exists():
        saved = json.loads(Path(path).read_text())
        if saved.get("config") == dataclasses.asdict(config) and saved.get("checkpoint") == str(ckpt_path):
            return saved
    if config.split not in SPLITS:
        raise ValueError(f"split must be one of {sorted(SPLITS)}, got {config.split!r}")
    from nlgoals.eval.phrasings import instruction_for

    instruction = instruction_for(config.phrasing)
    policy, pconfig, clipt, backbone, bb_size, normaliser = load_evaluation_models(ckpt_path, config.clipt)
    goals = Goals(clipt, backbone, config.modality, pconfig.policy.spec_dim, config.seed)
    ds = open_dataset(config.data, "lang")
    tasks = list(config.tasks or nlgoals_rs.tabletop_tasks())
    picked = start_windows(ds, tasks, config.num_rollouts, config.split)
    rows = [(task, i) for task in tasks for i in picked[task]]
    if not rows:
        raise ValueError(f"{config.data}: no {config.split} windows of the tasks {tasks}")
    t0 = time.perf_counter()
    chunk = config.num_envs or len(rows)
    success = np.zeros(len(rows), bool)
    steps = np.full(len(rows), -1, np.int64)
    for lo in range(0, len(rows), chunk):
        part = rows[lo : lo + chunk]
        eps = [ds[i] for _, i in part]
        goal_feats = None
        if config.modality == "visual":
            last = np.stack(
                [ds.frames(i, CAMERA, e["length"], e["length"] + 1)[0] for (_, i), e in zip(part, eps, strict=True)]
            )
            device = next(backbone.parameters()).device
            goal_feats = backbone.encode_images(resize(last, bb_size).to(device).permute(0, 3, 1, 2))
        done, took = run_rollouts(
            policy,
            goals,
            normaliser,
            (pconfig.frame_size, bb_size),
            np.stack([e["robot_obs"][0] for e in eps]),
            np.stack([e["scene_obs"][0] for e in eps]),
            [[task] for task, _ in part],
            max_steps=config.max_steps,
            reset_every=config.reset_every,
            goal_feats=goal_feats,
            seed=config.seed + lo,
            first_row=lo,
            threads=config.threads,
            progress=progress,
            instruction=instruction,
        )
        success[lo : lo + len(part)] = done == 1
        steps[lo : lo + len(part)] = took[:, 0]
    per_task = {}
    for task in tasks:
        k = [j for j, (t, _) in enumerate(rows) if t == task]
        if k:
            per_task[task] = {
                "rollouts": len(k),
                "start_states": len(set(picked[task])),
                "success_rate": float(success[k].mean()),
                "episodes": picked[task],
            }
    result = {
        "checkpoint": str(ckpt_path),
        "config": dataclasses.asdict(config),
        "summary": summary({t: v["success_rate"] for t, v in per_task.items()}),
        "per_task": per_task,
        "success": success.astype(int).tolist(),
        "steps": steps.tolist(),
        "seconds": time.perf_counter() - t0,
    }
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(result, indent=1) + "\n")
    return result


@dataclass
class ChainEvalConfig:
    """CALVIN's long-horizon protocol (spec §4.4), textual goals (held-out instructions)."""

    #: Chains of 5 tasks (CALVIN: 1000).
    num_sequences: int = 1000
    #: Steps allowed per task (CALVIN: 360).
    max_steps: int = 360
    reset_every: int = 28
    num_envs: int = 0
    seed: int = 0
    threads: int = 0
    #: CALVIN's own loop instead of batches: the chains one after another in one env, each starting
    #: with the gripper command the previous one ended with (CALVIN's robot keeps it over a reset),
    #: one action generator running through them all (``num_envs`` is then unused). What CALVIN's
    #: ``evaluate_policy`` computes with ``nlgoals.eval.calvin.CalvinModel``.
    sequential: bool = False


def evaluate_chains(ckpt_path, config: ChainEvalConfig, path=None, *, progress: bool = True) -> dict:
    """Success for 1..5 tasks in a row and the average chain length (written to ``path``)."""
    from nlgoals.eval.chains import physical_start, sample_sequences

    if path is not None and Path(path).exists():
        saved = json.loads(Path(path).read_text())
        if saved.get("config") == dataclasses.asdict(config) and saved.get("checkpoint") == str(ckpt_path):
            return saved
    policy, pconfig, clipt, backbone, bb_size, normaliser = load_evaluation_models(ckpt_path)
    goals = Goals(clipt, backbone, "textual", pconfig.policy.spec_dim, config.seed)
    sequences = sample_sequences(config.num_sequences)
    t0 = time.perf_counter()
    sizes = (pconfig.frame_size, bb_size)
    chunk = 1 if config.sequential else config.num_envs or len(sequences)
    driver = PolicyDriver(policy, goals, normaliser, sizes, 1, seed=config.seed) if config.sequential else None
    completed = np.zeros(len(sequences), np.int64)
    bar = tqdm(total=len(sequences), desc="chains", disable=not (progress and config.sequential))
    for lo in range(0, len(sequences), chunk):
        part = sequences[lo : lo + chunk]
        starts = [physical_start(state) for state, _ in part]
        robot = np.stack([r for r, _ in starts])
        if driver is not None:
            robot[:, 14] = driver.sent[:, 6]  # the command the last chain ended with
        done, _ = run_rollouts(
            policy,
            goals,
            normaliser,
            sizes,
            robot,
            np.stack([s for _, s in starts]),
            [list(seq) for _, seq in part],
            max_steps=config.max_steps,
            reset_every=config.reset_every,
            seed=config.seed + lo,
            first_row=lo,
            threads=config.threads,
            progress=progress and not config.sequential,
            driver=driver,
        )
        completed[lo : lo + len(part)] = done
        bar.update(len(part))
    bar.close()
    in_a_row = {str(i): float((completed >= i).mean()) for i in range(1, 6)}
    per_task: dict[str, list[int]] = {}
    for (_, seq), c in zip(sequences, completed, strict=True):
        for k, task in enumerate(seq[: c + 1]):
            per_task.setdefault(task, [0, 0])
            per_task[task][1] += 1
            per_task[task][0] += int(k < c)
    result = {
        "checkpoint": str(ckpt_path),
        "config": dataclasses.asdict(config),
        "in_a_row": in_a_row,
        "average_length": float(completed.mean()),
        "per_task": {t: {"successes": s, "attempts": a} for t, (s, a) in sorted(per_task.items())},
        "completed": completed.tolist(),
        "seconds": time.perf_counter() - t0,
    }
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(result, indent=1) + "\n")
    return result


def plot_per_task(results: dict[str, dict], path) -> None:
    """Per-task success bars, one colour per evaluated variant (``{label: evaluate_tabletop(...)}``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = [t for t in nlgoals_rs.tabletop_tasks() if any(t in r["per_task"] for r in results.values())]
    fig, ax = plt.subplots(figsize=(max(10, 0.42 * len(tasks) * max(1, len(results)) / 2), 4.4))
    width = 0.8 / max(len(results), 1)
    x = np.arange(len(tasks))
    for k, (label, r) in enumerate(results.items()):
        vals = [r["per_task"].get(t, {}).get("success_rate", np.nan) for t in tasks]
        ax.bar(x + (k - (len(results) - 1) / 2) * width, vals, width, label=label)
    ax.set_xticks(x, tasks, rotation=75, ha="right", fontsize=7)
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=7, ncol=min(len(results), 3))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_arguments(p) -> None:
    """``nlgoals eval tabletop`` flags."""
    p.add_argument("--policy", required=True, help="tabletop GCBC checkpoint.pt")
    p.add_argument(
        "--data", required=True, help="tabletop-lang dataset or CALVIN directory (held-out windows give the starts)"
    )
    p.add_argument("--modality", choices=MODALITIES, default="textual")
    p.add_argument("--num-rollouts", type=int, default=100, help="start states per task (thesis 100)")
    p.add_argument("--max-steps", type=int, default=240)
    p.add_argument("--reset-every", type=int, default=28, help="GRU reset period; 0 never (NCR)")
    p.add_argument("--clipt", default=None, help="make goals with this CLIPT instead (e.g. CLIPT-1P)")
    p.add_argument(
        "--phrasing",
        choices=sorted(PHRASINGS),
        default="held_out",
        help="textual goals: the held-out instructions, those in words training never used, or "
        "held_out_words:PART (the word split's held-out words for one part, or all)",
    )
    p.add_argument("--tasks", nargs="+", default=None, help="only these tasks")
    p.add_argument("--chains", type=int, default=0, help="instead: this many long-horizon 5-task chains")
    p.add_argument("--chain-steps", type=int, default=360, help="steps allowed per chained task (CALVIN 360)")
    p.add_argument("--num-envs", type=int, default=0, help="rollouts stepped together (0: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="results JSON (and a per-task PNG beside it)")
    p.set_defaults(run=_run)


def _run(args) -> int:
    if args.chains:
        cfg = ChainEvalConfig(
            num_sequences=args.chains,
            max_steps=args.chain_steps,
            reset_every=args.reset_every,
            num_envs=args.num_envs,
            seed=args.seed,
        )
        r = evaluate_chains(args.policy, cfg, args.out)
        print(json.dumps({"in_a_row": r["in_a_row"], "average_length": r["average_length"]}, indent=1))
        return 0
    config = TabletopEvalConfig(
        data=args.data,
        modality=args.modality,
        num_rollouts=args.num_rollouts,
        max_steps=args.max_steps,
        reset_every=args.reset_every,
        clipt=args.clipt,
        phrasing=args.phrasing,
        tasks=args.tasks,
        num_envs=args.num_envs,
        seed=args.seed,
    )
    r = evaluate_tabletop(args.policy, config, args.out)
    if args.out:
        plot_per_task({args.modality: r}, os.path.splitext(args.out)[0] + ".png")
    print(json.dumps(r["summary"], indent=1))
    for task, v in r["per_task"].items():
        print(f"{task:28s} {v['success_rate']:.2f} ({v['rollouts']})")
    return 0
