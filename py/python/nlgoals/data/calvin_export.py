"""``nlgoals export-calvin``: a tabletop dataset (``gen-dataset --preset tabletop-play`` or
``tabletop-lang``) written in CALVIN's on-disk layout (spec §5), which CALVIN's own loaders read.

Every state of every episode becomes one frame file ``episode_XXXXXXX.npz`` (7-digit global frame
index, training episodes first, then validation, consecutive; ``np.savez_compressed``) with
``actions``, ``rel_actions``, ``robot_obs``, ``scene_obs`` and the stored cameras' images. Our
episodes end in a state with no action after it, where CALVIN's rendered episodes drop that state;
we keep it and give it a *hold* action (absolute: its own TCP pose and gripper command; relative:
zero motion and the gripper command, which is what CALVIN's ``rel_actions`` formula gives for it).
Each split also gets ``ep_start_end_ids.npy``, ``ep_lens.npy``, ``scene_info.npy``,
``statistics.yaml`` (the training split's, in both) and ``lang_annotations/auto_lang_ann.npy``
(play: the episodes' annotation windows; lang: each episode whole), and the validation split
``lang_annotations/embeddings.npy``: each task's held-out instruction, after CALVIN's own validation
sentence when ``--calvin-annotations`` names CALVIN's ``new_playtable_validation.yaml`` (CALVIN's
evaluation looks a task's embedding up by that sentence, ``ann[0]``). Each split also gets a
``.hydra/merged_config.yaml`` from which CALVIN's ``get_env`` builds ``nlgoals_rs.calvin.CalvinEnv``.

Language embeddings come from a pluggable encoder, named on the command line: ``none`` (zeros of
CALVIN's width 384, recorded as such), ``minilm`` (the packaged all-MiniLM-L6-v2, 384-d),
``backbone:FILE`` (our backbone's text encoder: a
``pretrain-backbone`` file or ``openclip:MODEL:PRETRAINED``) or ``sentence-transformers:MODEL_DIR``
(a local model directory; the package must be installed). ``export.json`` at the root records the
source, the settings and what was written.

Resumable: frame files are written through a temporary file and a rename, so a file that exists is
complete; a rerun with the same settings skips them and writes the rest. The metadata files come
last, so CALVIN's loaders never see a half-written split."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

import nlgoals_rs
from nlgoals.atomic import write_atomically
from nlgoals.data.calvin import (
    EMBEDDINGS_FILE,
    EPISODES_FILE,
    LANG_DIR,
    LANG_FILE,
    LENS_FILE,
    SCENE_FILE,
    SPLIT_DIRS,
    STATISTICS_FILE,
)

#: CALVIN's sentence-embedding width (paraphrase-MiniLM-L6-v2), used for ``--embeddings none``.
CALVIN_EMB_DIM = 384
#: The scene name ``scene_info.npy`` gives our frames (our tabletop follows CALVIN's scene D).
SCENE = "calvin_scene_D"
EXPORT_FILE = "export.json"
FORMAT_VERSION = 1
EMBEDDING_KINDS = ("none", "minilm", "backbone:FILE", "sentence-transformers:MODEL_DIR")
#: States whose frames are read and written together.
CHUNK = 64


class ExportError(ValueError):
    """The source cannot be exported, or the output directory holds something else."""


@dataclass
class Embedder:
    """A sentence encoder: ``encode(texts) -> (n, dim) float32``, and what ``export.json`` records."""

    kind: str
    model: str | None
    dim: int
    encode: Callable[[list[str]], np.ndarray]

    def record(self) -> dict:
        return {"kind": self.kind, "model": self.model, "dim": self.dim}

    def __call__(self, texts: list[str]) -> np.ndarray:
        """(n, 1, dim) float32, CALVIN's ``language.emb`` layout."""
        if not texts:
            return np.zeros((0, 1, self.dim), np.float32)
        e = np.asarray(self.encode(list(texts)), np.float32).reshape(len(texts), -1)
        if e.shape[1] != self.dim:
            raise ExportError(f"the {self.kind} encoder returned width {e.shape[1]}, expected {self.dim}")
        return e[:, None, :]


def embedder_from_arg(spec: str | None) -> Embedder:
    """The encoder named by ``--embeddings`` (see the module's docstring)."""
    if spec is None:
        raise ExportError(
            "--embeddings is required: CALVIN's language loader reads language.emb, and a model trained on it "
            f"needs the same encoder at evaluation. Pass one of {', '.join(EMBEDDING_KINDS)}; 'minilm' is the "
            "packaged all-MiniLM-L6-v2 (CALVIN used its sibling paraphrase-MiniLM-L6-v2, also 384-d); 'none' "
            "writes zeros (and export.json says so), fine for CALVIN's vision-only training and for nlgoals, "
            "which embeds the instructions itself."
        )
    if spec == "none":
        return Embedder("none", None, CALVIN_EMB_DIM, lambda texts: np.zeros((len(texts), CALVIN_EMB_DIM), np.float32))
    if spec == "minilm":
        from nlgoals.backbones.minilm import shared_encoder

        try:
            enc = shared_encoder(None)
        except ImportError as e:
            raise ExportError(f"--embeddings minilm: {e}") from None
        return Embedder(
            "minilm", f"all-MiniLM-L6-v2 (sha256 {enc.digest[:16]})", enc.width, lambda t: enc.encode(t).numpy()
        )
    kind, _, arg = spec.partition(":")
    if kind == "backbone" and arg:
        import torch

        from nlgoals.backbones import backbone_from_arg
        from nlgoals.features import backbone_digest

        backbone = backbone_from_arg(arg)

        def encode(texts: list[str]) -> np.ndarray:
            with torch.no_grad():
                return backbone.encode_text(texts).float().cpu().numpy()

        return Embedder("backbone", f"{arg} (digest {backbone_digest(backbone)})", backbone.emb_dim, encode)
    if kind == "sentence-transformers" and arg:
        try:
            from sentence_transformers import SentenceTransformer
        except ImportError:
            raise ExportError(
                "--embeddings sentence-transformers:... needs the sentence-transformers package, which is not "
                "installed; use 'none' or 'backbone:FILE'"
            ) from None
        if not Path(arg).is_dir():
            raise ExportError(f"--embeddings {spec}: {arg} is not a local model directory (nothing is downloaded)")
        model = SentenceTransformer(arg, device="cpu")
        dim = int(model.get_sentence_embedding_dimension())
        return Embedder("sentence-transformers", str(Path(arg).resolve()), dim, lambda t: model.encode(t))
    raise ExportError(f"--embeddings {spec!r}: expected one of {', '.join(EMBEDDING_KINDS)}")


def hold_action(robot_obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(absolute, relative) action of a state with no action after it: stay where it is, keep the
    last gripper command (``robot_obs[14]``)."""
    absolute = np.concatenate([robot_obs[:6], robot_obs[14:15]])
    relative = np.concatenate([np.zeros(6), robot_obs[14:15]])
    return absolute, relative


def frame_name(idx: int) -> str:
    return f"episode_{idx:07d}.npz"


def save_frame(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` into a hidden temporary file beside ``path`` (no ``.npz`` suffix, so
    CALVIN's file scans never see it), then a rename."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    tmp.replace(path)


def _checked(ds, i: int, source: Path) -> dict:
    """Episode ``i`` of the source with its arrays' shapes checked (errors name the episode and field)."""
    ep = ds[i]
    k = int(ep["length"])
    expected = {"robot_obs": (k + 1, 15), "scene_obs": (k + 1, 24), "actions": (k, 7), "rel_actions": (k, 7)}
    for key, shape in expected.items():
        if ep[key].shape != shape:
            raise ExportError(
                f"{source}: episode {i} ({ep['split']} {ep['index']}): {key} has shape "
                f"{ep[key].shape}, expected {shape}"
            )
    return ep


def _windows(ds, ep: dict, i: int, source: Path) -> list[tuple[int, int, str, str]]:
    """The episode's language windows (start, end inclusive, task, instruction), frames relative to it."""
    k = int(ep["length"])
    if ep["level"] != "play":  # a tabletop-lang episode is one window, whole
        return [(0, k, ds.tasks[ep["task"]], ep["instruction"])]
    out = []
    for j, w in enumerate(ep["windows"]):
        s, e = int(w["start"]), int(w["end"])
        if not 0 <= s <= e <= k:
            raise ExportError(f"{source}: episode {i}: windows[{j}] spans {s}..{e}, outside its {k + 1} states")
        out.append((s, e, w["task"], w["instruction"]))
    return out


def _settings(source: Path, splits, embedder: Embedder, first_frame: int, annotations: Path | None) -> dict:
    manifest = source / "manifest.json"
    if not manifest.exists():
        raise ExportError(f"{source}: no manifest.json (not a finished gen-dataset directory)")
    return {
        "format": "calvin",
        "format_version": FORMAT_VERSION,
        "source": str(source.resolve()),
        "source_manifest_sha256": hashlib.sha256(manifest.read_bytes()).hexdigest(),
        "splits": list(splits),
        "first_frame": first_frame,
        "embeddings": embedder.record(),
        "calvin_annotations": None
        if annotations is None
        else {"path": str(annotations.resolve()), "sha256": hashlib.sha256(annotations.read_bytes()).hexdigest()},
    }


def read_calvin_annotations(path: str | os.PathLike) -> dict[str, str]:
    """CALVIN's validation instructions (``calvin_models/conf/annotations/new_playtable_validation.yaml``):
    task -> the sentence its evaluation gives the model (``val_annotations[task][0]``), for all 34 tasks."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ExportError(f"--calvin-annotations {path}: missing") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise ExportError(f"--calvin-annotations {path}: not readable YAML ({e})") from None
    if not isinstance(data, dict):
        raise ExportError(f"{path}: expected a mapping of task -> [instruction, ...], got {type(data).__name__}")
    tasks = nlgoals_rs.tabletop_tasks()
    missing = [t for t in tasks if t not in data]
    if missing:
        raise ExportError(f"{path}: no instruction for {', '.join(missing)} (not CALVIN's validation annotations?)")
    out = {}
    for t in tasks:
        v = data[t]
        if not isinstance(v, list) or not v or not all(isinstance(x, str) and x.strip() for x in v):
            raise ExportError(f"{path}: {t}: expected a non-empty list of sentences, got {v!r}")
        out[t] = v[0]
    return out


def merged_config_yaml(scene: str, cameras: list[str]) -> str:
    """A ``.hydra/merged_config.yaml`` from which CALVIN's ``get_env`` builds our env
    (``nlgoals_rs.calvin.CalvinEnv`` in ``PlayTableSimEnv``'s place), with the cameras stored."""
    import yaml

    from nlgoals_rs.calvin import BULLET_TIME_STEP, CAMERA_SIZES, CONTROL_FREQ, INITIAL_JOINTS

    letter = scene.removeprefix("calvin_scene_")
    names = sorted({c.split("_", 1)[1] for c in cameras if c.split("_", 1)[1] in CAMERA_SIZES})
    config = {
        "seed": 0,
        "use_vr": False,
        "data_path": "data",
        "cameras": {n: {"name": n, "width": CAMERA_SIZES[n][0], "height": CAMERA_SIZES[n][1]} for n in names},
        "robot": {
            "filename": "franka_panda/panda_longer_finger.urdf",
            "euler_obs": True,
            "use_target_pose": True,
            "magic_scaling_factor_pos": 1,
            "magic_scaling_factor_orn": 1,
            "initial_joint_positions": list(INITIAL_JOINTS),
        },
        "scene": {
            "global_scaling": 0.8,
            "euler_obs": True,
            "objects": {"fixed_objects": {"table": {"file": f"calvin_table_{letter}/urdf/calvin_table_{letter}.urdf"}}},
        },
        "env": {
            "_target_": "nlgoals_rs.calvin.CalvinEnv",
            "_recursive_": False,
            "cameras": "${cameras}",
            "seed": 0,
            "bullet_time_step": BULLET_TIME_STEP,
            "use_vr": "${use_vr}",
            "show_gui": False,
            "robot_cfg": "${robot}",
            "scene_cfg": "${scene}",
            "use_scene_info": False,
            "use_egl": False,
            "control_freq": CONTROL_FREQ,
        },
    }
    head = "# Written by nlgoals export-calvin: CALVIN's get_env builds nlgoals_rs.calvin.CalvinEnv from this.\n"
    return head + yaml.safe_dump(config, sort_keys=False)


def _check_out(out: Path, settings: dict) -> None:
    record = out / EXPORT_FILE
    if record.exists():
        old = json.loads(record.read_text())
        for key, value in settings.items():
            if old.get(key) != value:
                raise ExportError(
                    f"{record}: this directory holds an export with {key} = {old.get(key)!r}, not {value!r}; "
                    "export into another directory"
                )
    elif out.exists() and any(out.iterdir()):
        raise ExportError(f"{out}: exists and is not an export-calvin directory (no {EXPORT_FILE}); refusing to write")


def _yaml_list(v) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def statistics_yaml(robot_obs: np.ndarray, scene_obs: np.ndarray, actions: np.ndarray) -> str:
    """CALVIN's ``statistics.yaml``: ``NormalizeVector`` mean/std of ``robot_obs`` and
    ``scene_obs`` (population std, as CALVIN's script computes) and ``act_min_bound`` /
    ``act_max_bound`` of the absolute actions, over the training frames."""
    lines = ["# Normalisation statistics of the training frames, written by nlgoals export-calvin."]
    for key, a in (("robot_obs", robot_obs), ("scene_obs", scene_obs)):
        lines += [
            f"{key}:",
            "  - _target_: calvin_agent.utils.transforms.NormalizeVector",
            f"    mean: {_yaml_list(a.mean(0))}",
            f"    std: {_yaml_list(a.std(0))}",
        ]
    lines += [f"act_max_bound: {_yaml_list(actions.max(0))}", f"act_min_bound: {_yaml_list(actions.min(0))}", ""]
    return "\n".join(lines)


def _save_npy(path: Path, value, *, pickled: bool = False) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda tmp: np.save(tmp, value, allow_pickle=pickled))


def export_calvin(
    source: str | os.PathLike,
    out: str | os.PathLike,
    *,
    embeddings: Embedder,
    splits: tuple[str, ...] = ("train", "val"),
    first_frame: int = 0,
    calvin_annotations: str | os.PathLike | None = None,
    workers: int = 0,
    progress: bool = True,
) -> dict:
    """Write ``source`` (our tabletop dataset) into ``out`` in CALVIN's layout; returns
    ``export.json``'s record. Frame indices run over both splits (training first) from
    ``first_frame`` whichever ``splits`` are written, so they are the same in any export."""
    source, out = Path(source), Path(out)
    bad = [s for s in splits if s not in SPLIT_DIRS]
    if bad or not splits:
        raise ExportError(f"splits must be among {sorted(SPLIT_DIRS)}, got {list(splits)}")
    if first_frame < 0 or first_frame > 10**7:
        raise ExportError(f"first frame must be in 0..10^7 (7-digit file names), got {first_frame}")
    annotations = None if calvin_annotations is None else Path(calvin_annotations)
    settings = _settings(source, splits, embeddings, first_frame, annotations)
    calvin_val = None if annotations is None else read_calvin_annotations(annotations)
    ds = nlgoals_rs.TabletopDataset(source)
    info = ds.info()
    codes = {"train": 0, "val": 1}
    order = {s: np.flatnonzero(info["split"] == codes[s]) for s in ("train", "val")}
    # Global frames: every episode's states, training then validation, consecutive.
    first, g = {}, first_frame
    for s in ("train", "val"):
        for i in order[s].tolist():
            first[i] = g
            g += int(info["length"][i]) + 1
    if g - 1 >= 10**7:
        raise ExportError(f"{source}: {g - first_frame} frames from {first_frame} do not fit 7-digit file names")
    if len(order["train"]) == 0:
        raise ExportError(f"{source}: no training episodes to compute statistics.yaml from")
    _check_out(out, settings)
    out.mkdir(parents=True, exist_ok=True)
    write_atomically(
        out / EXPORT_FILE, lambda tmp: tmp.write_text(json.dumps({**settings, "complete": False}, indent=1))
    )
    cameras = list(ds.cameras)
    total = int(sum(info["length"][order[s]].sum() + len(order[s]) for s in splits))
    bar = tqdm(total=total, desc="export-calvin", unit="frame", disable=not progress)
    pool = ThreadPoolExecutor(max(1, workers or os.cpu_count() or 1))
    written = skipped = 0
    try:
        meta = {}
        for split in splits:
            d = out / SPLIT_DIRS[split]
            d.mkdir(exist_ok=True)
            for stale in d.glob(".episode_*.part"):
                stale.unlink()
            spans, windows = [], []
            for i in order[split].tolist():
                ep = _checked(ds, i, source)
                k, g0 = int(ep["length"]), first[i]
                spans.append((g0, g0 + k))
                windows += [(g0 + s, g0 + e, t, text) for s, e, t, text in _windows(ds, ep, i, source)]
                todo = [t for t in range(k + 1) if not (d / frame_name(g0 + t)).exists()]
                skipped += k + 1 - len(todo)
                bar.update(k + 1 - len(todo))
                for c0 in range(0, len(todo), CHUNK):
                    chunk = todo[c0 : c0 + CHUNK]
                    lo, hi = chunk[0], chunk[-1] + 1
                    images = {c: ds.frames(i, c, lo, hi) for c in cameras}
                    jobs = []
                    for t in chunk:
                        if t < k:
                            act, rel = ep["actions"][t], ep["rel_actions"][t]
                        else:
                            act, rel = hold_action(ep["robot_obs"][t])
                        arrays = {
                            "actions": np.asarray(act, np.float64),
                            "rel_actions": np.asarray(rel, np.float64),
                            "robot_obs": ep["robot_obs"][t],
                            "scene_obs": ep["scene_obs"][t],
                            **{c: images[c][t - lo] for c in cameras},
                        }
                        jobs.append(pool.submit(save_frame, d / frame_name(g0 + t), arrays))
                    for job in jobs:
                        job.result()
                        bar.update(1)
                    written += len(chunk)
            meta[split] = (spans, windows)
        stats = _training_statistics(ds, order["train"], source)
        held_out = {t: nlgoals_rs.tabletop_instructions(t)[1] for t in nlgoals_rs.tabletop_tasks()}
        summary = {}
        for split, (spans, windows) in meta.items():
            d = out / SPLIT_DIRS[split]
            _write_split_metadata(
                d, spans, windows, stats, embeddings, held_out if split == "val" else None, calvin_val, cameras
            )
            summary[split] = {
                "episodes": len(spans),
                "frames": int(sum(e - s + 1 for s, e in spans)),
                "first_frame": spans[0][0] if spans else None,
                "last_frame": spans[-1][1] if spans else None,
                "language_windows": len(windows),
            }
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        bar.close()
    record = {
        **settings,
        "complete": True,
        "cameras": cameras,
        "last_frame_action": "hold",
        "statistics": "training frames",
        "not_written": ["rgb_tactile", "depth_tactile"]
        + [c for c in ("rgb_static", "rgb_gripper", "depth_static", "depth_gripper") if c not in cameras],
        "written_splits": summary,
        "frames_written": written,
        "frames_kept": skipped,
    }
    write_atomically(out / EXPORT_FILE, lambda tmp: tmp.write_text(json.dumps(record, indent=1) + "\n"))
    return record


def _training_statistics(ds, ids: np.ndarray, source: Path) -> str:
    """``statistics.yaml`` over the training split's frames as written (hold actions included)."""
    robot, scene, actions = [], [], []
    for i in ids.tolist():
        ep = _checked(ds, i, source)
        robot.append(ep["robot_obs"])
        scene.append(ep["scene_obs"])
        actions += [ep["actions"], hold_action(ep["robot_obs"][-1])[0][None]]
    return statistics_yaml(np.concatenate(robot), np.concatenate(scene), np.concatenate(actions))


def _write_split_metadata(
    d: Path,
    spans,
    windows,
    stats: str,
    embedder: Embedder,
    held_out: dict | None,
    calvin_val: dict | None,
    cameras: list[str],
) -> None:
    ids = np.array(spans, np.int64).reshape(-1, 2)
    lang = {
        "language": {
            "ann": [w[3] for w in windows],
            "task": [w[2] for w in windows],
            "emb": embedder([w[3] for w in windows]),
        },
        "info": {"indx": [(int(w[0]), int(w[1])) for w in windows], "episodes": []},
    }
    _save_npy(d / LANG_DIR / LANG_FILE, lang, pickled=True)
    if held_out is not None:
        # CALVIN's evaluation looks a task's embedding up by its own validation sentence
        # (``ann[0]``), so that comes first where known; ours follows it.
        table = {}
        for t in held_out:
            ann = ([calvin_val[t]] if calvin_val else []) + [held_out[t]]
            table[t] = {"emb": embedder(ann), "ann": ann}
        _save_npy(d / LANG_DIR / EMBEDDINGS_FILE, table, pickled=True)
    hydra = d / ".hydra"
    hydra.mkdir(exist_ok=True)
    write_atomically(hydra / "merged_config.yaml", lambda tmp: tmp.write_text(merged_config_yaml(SCENE, cameras)))
    write_atomically(d / STATISTICS_FILE, lambda tmp: tmp.write_text(stats))
    scene = {SCENE: [int(ids[:, 0].min()), int(ids[:, 1].max())]} if len(ids) else {}
    _save_npy(d / SCENE_FILE, scene, pickled=True)
    _save_npy(d / LENS_FILE, ids[:, 1] - ids[:, 0] + 1)
    _save_npy(d / EPISODES_FILE, ids)  # last: its presence makes the split a CALVIN split


def add_arguments(p) -> None:
    """``nlgoals export-calvin`` flags."""
    p.add_argument("dataset", help="a tabletop dataset directory (gen-dataset --preset tabletop-play|tabletop-lang)")
    p.add_argument("out", help="output directory: training/ and validation/ in CALVIN's layout")
    p.add_argument("--split", choices=["train", "val", "both"], default="both", help="which splits to write")
    p.add_argument(
        "--embeddings",
        default=None,
        help="language.emb encoder: none (zeros, recorded), minilm (all-MiniLM-L6-v2, packaged), backbone:FILE "
        "(ours: pretrain-backbone file or openclip:MODEL:PRETRAINED) or sentence-transformers:MODEL_DIR (required)",
    )
    p.add_argument("--first-frame", type=int, default=0, help="global index of the first frame (default 0)")
    p.add_argument(
        "--calvin-annotations",
        default=None,
        metavar="FILE",
        help="CALVIN's new_playtable_validation.yaml (in a CALVIN checkout, calvin_models/conf/annotations/): "
        "embeddings.npy then puts each task's CALVIN sentence first, where CALVIN's evaluation looks it up",
    )
    p.add_argument("--workers", type=int, default=0, help="compression threads (0: every core)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=_run)


def _run(args) -> int:
    import sys

    splits = ("train", "val") if args.split == "both" else (args.split,)
    try:
        embedder = embedder_from_arg(args.embeddings)
        record = export_calvin(
            args.dataset,
            args.out,
            embeddings=embedder,
            splits=splits,
            first_frame=args.first_frame,
            calvin_annotations=args.calvin_annotations,
            workers=args.workers,
            progress=not args.no_progress,
        )
    except ExportError as e:
        print(f"nlgoals export-calvin: {e}", file=sys.stderr)
        return 2
    print(json.dumps(record["written_splits"], indent=1))
    return 0
