"""CALVIN's on-disk dataset format, read lazily (spec §5; what calvin_agent's ``DiskDataset``
reads): a root with ``training/`` and ``validation/``, each one ``.npz`` file per frame named by
its global frame index, the episodes' inclusive frame ranges (``ep_start_end_ids.npy``), the
language windows (``lang_annotations/auto_lang_ann.npy``) and the normalisation statistics
(``statistics.yaml``).

``CalvinDataset`` exposes the surface the tabletop loaders use of ``nlgoals_rs.TabletopDataset``
(``info``, ``tasks``, ``cameras``, ``episode[i]``, ``frames``, ``manifest["statistics"]``), in one of
two views: ``"play"`` (an episode is one of ``ep_start_end_ids``' ranges, for GCBC) or ``"lang"``
(an episode is one language window, for the backbone, CLIPT and the evaluation's starts). Opening
reads only the small metadata files and lists the directories; frames are read from their files as
they are asked for, one ``.npz`` member each, so a split of hundreds of GB is never held in memory.

Conventions: a CALVIN episode of ``n`` frames is read as ``n`` states and the first ``n - 1``
frames' actions (as our episodes: the last state has no action taken from it); the last frame's own
stored action stays readable through ``frame``. Every problem raises ``CalvinFormatError`` naming
the file and key."""

from __future__ import annotations

import hashlib
import os
import re
import zipfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nlgoals.data.npy import UnsafePickleError, load_npy

#: Our split names -> CALVIN's directory names.
SPLIT_DIRS = {"train": "training", "val": "validation"}
SPLIT_CODES = {"train": 0, "val": 1}
#: The state and action vectors every frame file holds, with their lengths.
VECTORS = {"actions": 7, "rel_actions": 7, "robot_obs": 15, "scene_obs": 24}
#: The camera images a frame file may hold (CALVIN's sizes): shape and dtype.
CAMERAS = {
    "rgb_static": ((200, 200, 3), np.uint8),
    "depth_static": ((200, 200), np.float32),
    "rgb_gripper": ((84, 84, 3), np.uint8),
    "depth_gripper": ((84, 84), np.float32),
}
#: Keys a frame file may hold that we do not read (CALVIN's tactile sensor).
IGNORED_KEYS = ("rgb_tactile", "depth_tactile")
EPISODES_FILE = "ep_start_end_ids.npy"
LENS_FILE = "ep_lens.npy"
SCENE_FILE = "scene_info.npy"
STATISTICS_FILE = "statistics.yaml"
LANG_DIR = "lang_annotations"
LANG_FILE = "auto_lang_ann.npy"
EMBEDDINGS_FILE = "embeddings.npy"
_FRAME_NAME = re.compile(r"^(?P<prefix>[^.]*?)(?P<number>\d+)\.npz$")


class CalvinFormatError(ValueError):
    """A CALVIN directory that breaks the format; the message names the file and key."""


def is_calvin_dir(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a CALVIN dataset root (``training/`` or ``validation/`` holding
    ``ep_start_end_ids.npy``) or one such split directory."""
    p = Path(path)
    return any((p / d / EPISODES_FILE).is_file() for d in SPLIT_DIRS.values()) or (p / EPISODES_FILE).is_file()


def split_dirs(path: str | os.PathLike) -> dict[str, Path]:
    """The split directories of a CALVIN root, or ``{split: path}`` for a split directory itself
    (its split from its name, as CALVIN's loaders tell: ``validation`` in it, else training)."""
    p = Path(path)
    found = {s: p / d for s, d in SPLIT_DIRS.items() if (p / d / EPISODES_FILE).is_file()}
    if found:
        return found
    if (p / EPISODES_FILE).is_file():
        return {"val" if "validation" in p.resolve().as_posix().split("/")[-1] else "train": p}
    raise CalvinFormatError(
        f"{p}: not a CALVIN dataset (no training/{EPISODES_FILE}, validation/{EPISODES_FILE} or {EPISODES_FILE})"
    )


def _load_npy(path: Path, *, pickled: bool = False):
    """An ``.npy`` file; a pickled one is read as data only (``nlgoals.data.npy``), so a planted
    file cannot run code."""
    try:
        return load_npy(path, pickled=pickled)
    except FileNotFoundError:
        raise CalvinFormatError(f"{path}: missing") from None
    except UnsafePickleError as e:
        raise CalvinFormatError(str(e)) from None
    except (ValueError, OSError, EOFError) as e:
        raise CalvinFormatError(f"{path}: not a readable .npy file ({e})") from None


def _get(d, keys: str, path: Path):
    """``d["a"]["b"]`` for ``keys="a.b"``, or an error naming the file and the key."""
    cur = d
    for k in keys.split("."):
        if not isinstance(cur, Mapping) or k not in cur:
            raise CalvinFormatError(f"{path}: no key {keys}")
        cur = cur[k]
    return cur


@dataclass
class LangWindow:
    """One language window: frames ``start..end`` (global indices, ``end`` inclusive)."""

    split: str
    start: int
    end: int
    task: str
    instruction: str
    #: Its row of ``language.emb``.
    emb_row: int


class CalvinSplit:
    """One split directory: its episodes, frame files, language windows and statistics."""

    def __init__(self, path: Path, name: str):
        self.path, self.name = path, name
        ids_path = path / EPISODES_FILE
        ids = _load_npy(ids_path)
        if ids.ndim != 2 or ids.shape[1] != 2 or not np.issubdtype(ids.dtype, np.integer):
            raise CalvinFormatError(f"{ids_path}: shape {ids.shape} {ids.dtype}, expected (N, 2) integers")
        self.episodes = ids.astype(np.int64)
        for k, (s, e) in enumerate(self.episodes.tolist()):
            if s < 0 or e < s:
                raise CalvinFormatError(f"{ids_path}: episode {k} is ({s}, {e}); expected 0 <= start <= end")
        order = np.argsort(self.episodes[:, 0], kind="stable")
        spans = self.episodes[order]
        clash = np.flatnonzero(spans[1:, 0] <= spans[:-1, 1])
        if len(clash):
            a, b = order[clash[0]], order[clash[0] + 1]
            raise CalvinFormatError(
                f"{ids_path}: episodes {a} {tuple(self.episodes[a])} and {b} {tuple(self.episodes[b])} overlap"
            )
        lens_path = path / LENS_FILE
        if lens_path.exists():
            lens = _load_npy(lens_path)
            expected = self.episodes[:, 1] - self.episodes[:, 0] + 1
            if lens.shape != expected.shape or not np.array_equal(lens, expected):
                raise CalvinFormatError(
                    f"{lens_path}: {lens.tolist()[:8]} does not match the lengths of {EPISODES_FILE}'s ranges "
                    f"{expected.tolist()[:8]}"
                )
        self._scan_frames()
        self.statistics = read_statistics(path / STATISTICS_FILE) if (path / STATISTICS_FILE).exists() else None
        self.lang_path: Path | None = None
        self.windows: list[LangWindow] = []
        self.lang_emb: np.ndarray | None = None
        for candidate in (path / LANG_DIR / LANG_FILE, path / LANG_FILE):  # CALVIN's loader tries both
            if candidate.exists():
                self.lang_path = candidate
                self._read_lang(candidate)
                break
        emb_path = path / LANG_DIR / EMBEDDINGS_FILE
        self.embeddings = read_embeddings(emb_path) if emb_path.exists() else None

    def _scan_frames(self) -> None:
        """List the frame files once: their naming pattern, and no gap inside any episode."""
        numbers, patterns, size = [], {}, 0
        with os.scandir(self.path) as it:
            for entry in it:
                m = _FRAME_NAME.match(entry.name)
                if m is None or not entry.is_file():
                    continue
                key = (m["prefix"], len(m["number"]))
                patterns.setdefault(key, entry.name)
                numbers.append(int(m["number"]))
                size += entry.stat().st_size
        if len(patterns) > 1:
            a, b = list(patterns.values())[:2]
            raise CalvinFormatError(f"{self.path}: frame files follow two naming patterns ({a}, {b})")
        if not patterns:
            raise CalvinFormatError(f"{self.path}: no frame files (episode_XXXXXXX.npz)")
        ((self.prefix, self.digits),) = patterns
        present = np.sort(np.asarray(numbers, np.int64))
        for k, (s, e) in enumerate(self.episodes.tolist()):
            lo, hi = np.searchsorted(present, s), np.searchsorted(present, e, side="right")
            if hi - lo != e - s + 1:
                have = present[lo:hi]
                want = np.arange(s, e + 1)
                missing = int(want[np.flatnonzero(~np.isin(want, have))[0]])
                raise CalvinFormatError(
                    f"{self.file(missing)}: missing, a gap in the frame numbering of episode {k} "
                    f"({s}..{e} in {EPISODES_FILE})"
                )
        self.frame_count, self.frame_bytes = len(present), size

    def _read_lang(self, path: Path) -> None:
        data = _load_npy(path, pickled=True)
        if not isinstance(data, Mapping):
            raise CalvinFormatError(f"{path}: expected a pickled dict, got {type(data).__name__}")
        anns = list(_get(data, "language.ann", path))
        tasks = list(_get(data, "language.task", path))
        emb = np.asarray(_get(data, "language.emb", path))
        indx = list(_get(data, "info.indx", path))
        if not len(anns) == len(tasks) == len(indx):
            raise CalvinFormatError(
                f"{path}: language.ann has {len(anns)} entries, language.task {len(tasks)}, info.indx {len(indx)}"
            )
        if len(indx) and (emb.ndim != 3 or emb.shape[0] != len(indx) or emb.shape[1] != 1):
            raise CalvinFormatError(f"{path}: language.emb has shape {emb.shape}, expected ({len(indx)}, 1, D)")
        starts, ends = self.episodes[:, 0], self.episodes[:, 1]
        for j, (w, task, ann) in enumerate(zip(indx, tasks, anns, strict=True)):
            try:
                s, e = (int(v) for v in w)
            except (TypeError, ValueError):
                raise CalvinFormatError(f"{path}: info.indx[{j}] is {w!r}, expected (start, end)") from None
            inside = np.flatnonzero((starts <= s) & (e <= ends))
            if e < s or len(inside) == 0:
                raise CalvinFormatError(
                    f"{path}: info.indx[{j}] = ({s}, {e}) is outside every episode of {self.path / EPISODES_FILE}"
                )
            if not isinstance(task, str) or not isinstance(ann, str):
                raise CalvinFormatError(f"{path}: language.task[{j}] and language.ann[{j}] must be strings")
            self.windows.append(LangWindow(self.name, s, e, task, ann, j))
        self.lang_emb = emb

    def file(self, idx: int) -> Path:
        """The file of global frame ``idx``."""
        return self.path / f"{self.prefix}{idx:0{self.digits}d}.npz"

    def read(self, idx: int, keys) -> dict[str, np.ndarray]:
        """``keys`` of frame ``idx``, each checked for its shape (and dtype kind)."""
        path = self.file(idx)
        try:
            with np.load(path) as z:
                out = {}
                for k in keys:
                    if k not in z.files:
                        raise CalvinFormatError(f"{path}: no key {k!r} (keys: {sorted(z.files)})")
                    out[k] = z[k]
        except CalvinFormatError:
            raise
        except FileNotFoundError:
            raise CalvinFormatError(f"{path}: missing") from None
        except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
            raise CalvinFormatError(f"{path}: not a readable .npz file ({e})") from None
        for k, a in out.items():
            check_array(path, k, a)
        return out


def check_array(path, key: str, a: np.ndarray) -> None:
    """A frame file's ``key`` has CALVIN's shape (and a numeric dtype of the right kind)."""
    if key in VECTORS:
        if a.shape != (VECTORS[key],) or a.dtype.kind not in "fiu":
            raise CalvinFormatError(f"{path}: {key} has shape {a.shape} {a.dtype}, expected ({VECTORS[key]},) numbers")
    elif key in CAMERAS:
        shape, dtype = CAMERAS[key]
        if a.shape != shape or np.dtype(a.dtype).kind != np.dtype(dtype).kind:
            raise CalvinFormatError(f"{path}: {key} has shape {a.shape} {a.dtype}, expected {shape} {np.dtype(dtype)}")


def _vector(stats, key: str, field: str, n: int, path: Path) -> list[float]:
    v = stats.get(field) if isinstance(stats, Mapping) else None
    if v is None:
        raise CalvinFormatError(f"{path}: no key {key}.{field}")
    try:
        out = [float(x) for x in v]
    except (TypeError, ValueError):
        raise CalvinFormatError(f"{path}: {key}.{field} is not a list of numbers") from None
    if len(out) != n:
        raise CalvinFormatError(f"{path}: {key}.{field} has {len(out)} entries, expected {n}")
    return out


def read_statistics(path: str | os.PathLike) -> dict:
    """A ``statistics.yaml`` as the manifest's ``statistics``: ``robot_obs``/``scene_obs``
    ``mean``/``std`` (from their ``NormalizeVector`` transform) and ``actions`` ``min``/``max``
    (``act_min_bound``/``act_max_bound``), each present only when the file has it."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise CalvinFormatError(f"{path}: not YAML ({e})") from None
    if not isinstance(data, Mapping):
        raise CalvinFormatError(f"{path}: expected a mapping at the top level")
    out: dict = {}
    for key, n in (("robot_obs", 15), ("scene_obs", 24)):
        if key not in data:
            continue
        transforms = data[key] if isinstance(data[key], list) else [data[key]]
        norm = [
            t for t in transforms if isinstance(t, Mapping) and str(t.get("_target_", "")).endswith("NormalizeVector")
        ]
        if not norm:
            raise CalvinFormatError(f"{path}: {key} has no NormalizeVector transform (its mean and std)")
        out[key] = {"mean": _vector(norm[0], key, "mean", n, path), "std": _vector(norm[0], key, "std", n, path)}
    if "act_min_bound" in data or "act_max_bound" in data:
        out["actions"] = {
            "min": _vector(data, "", "act_min_bound", 7, path),
            "max": _vector(data, "", "act_max_bound", 7, path),
        }
    return out


def read_embeddings(path: str | os.PathLike) -> dict[str, dict]:
    """A validation ``embeddings.npy``: task -> ``{"emb": (n, 1, D), "ann": [n strings]}``."""
    path = Path(path)
    data = _load_npy(path, pickled=True)
    if not isinstance(data, Mapping):
        raise CalvinFormatError(f"{path}: expected a pickled dict of tasks, got {type(data).__name__}")
    for task, v in data.items():
        emb, ann = _get(v, "emb", path / str(task)), _get(v, "ann", path / str(task))
        if np.ndim(emb) != 3 or np.shape(emb)[0] != len(ann):
            raise CalvinFormatError(f"{path}: {task}.emb has shape {np.shape(emb)}, expected ({len(ann)}, 1, D)")
    return dict(data)


class LazyEpisode(Mapping):
    """An episode's fields; the per-frame arrays are read from the frame files when first asked for."""

    def __init__(self, fields: dict, loader):
        self._fields, self._loader, self._arrays = fields, loader, None

    def _all(self) -> dict:
        if self._arrays is None:
            self._arrays = self._loader()
        return self._arrays

    def __getitem__(self, key):
        if key in self._fields:
            return self._fields[key]
        if key in ("robot_obs", "scene_obs", "actions", "rel_actions"):
            return self._all()[key]
        raise KeyError(key)

    def __iter__(self) -> Iterator:
        yield from self._fields
        yield from ("robot_obs", "scene_obs", "actions", "rel_actions")

    def __len__(self) -> int:
        return len(self._fields) + 4


class CalvinDataset:
    """A CALVIN directory (a root or one split directory) as tabletop episodes: ``view="play"``
    (``ep_start_end_ids``' episodes, training then validation) or ``view="lang"`` (the language
    windows of ``auto_lang_ann.npy``, training then validation). Picklable (it holds no open files)."""

    def __init__(self, path: str | os.PathLike, view: str = "play"):
        if view not in ("play", "lang"):
            raise ValueError(f"view must be 'play' or 'lang', got {view!r}")
        self.path, self.view = Path(path), view
        self._cameras: list[str] | None = None
        self.splits = {s: CalvinSplit(p, s) for s, p in split_dirs(path).items()}
        if len(self.splits) == 2:
            a, b = (self.splits[s] for s in ("train", "val"))
            for s, e in b.episodes.tolist():
                hit = np.flatnonzero((a.episodes[:, 0] <= e) & (s <= a.episodes[:, 1]))
                if len(hit):
                    raise CalvinFormatError(
                        f"{b.path / EPISODES_FILE}: frames {s}..{e} are also in {a.path / EPISODES_FILE} "
                        f"(episode {hit[0]}): frame indices must be unique across splits"
                    )
        self._episodes = [(name, int(s), int(e)) for name, sp in self.splits.items() for s, e in sp.episodes.tolist()]
        self._windows = [w for sp in self.splits.values() for w in sp.windows]
        from nlgoals_rs import tabletop_tasks

        known = list(tabletop_tasks())
        self._tasks = ["play"] if view == "play" else known + sorted({w.task for w in self._windows} - set(known))
        if view == "lang" and not self._windows:
            names = [str(sp.path / LANG_DIR / LANG_FILE) for sp in self.splits.values()]
            raise CalvinFormatError(f"{self.path}: no language windows ({', '.join(names)})")

    # -- the surface of nlgoals_rs.TabletopDataset -------------------------------------------------

    @property
    def tasks(self) -> list[str]:
        """``["play"]`` (play view) or CALVIN's 34 task names, then any other name the windows use."""
        return list(self._tasks)

    @property
    def cameras(self) -> list[str]:
        """The cameras the frame files hold (looked up in the first frame of the first split)."""
        if self._cameras is not None:
            return list(self._cameras)
        sp = next(iter(self.splits.values()))
        path = sp.file(int(sp.episodes[0, 0]))
        try:
            with np.load(path) as z:
                keys = set(z.files)
        except (OSError, ValueError, zipfile.BadZipFile) as e:
            raise CalvinFormatError(f"{path}: not a readable .npz file ({e})") from None
        self._cameras = [c for c in CAMERAS if c in keys]
        return list(self._cameras)

    @property
    def statistics(self) -> dict | None:
        """The training split's ``statistics.yaml`` (the validation split's when there is no
        training split), in the manifest's layout, or None."""
        sp = self.splits.get("train") or self.splits["val"]
        return sp.statistics

    @property
    def statistics_path(self) -> Path:
        sp = self.splits.get("train") or self.splits["val"]
        return sp.path / STATISTICS_FILE

    @property
    def manifest(self) -> dict:
        """What loaders read of a manifest: ``statistics`` (see ``statistics``), ``tasks``, ``format``."""
        return {"format": "calvin", "statistics": self.statistics, "tasks": self.tasks}

    def __len__(self) -> int:
        return len(self._episodes) if self.view == "play" else len(self._windows)

    def _span(self, i: int) -> tuple[str, int, int]:
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"episode {i} out of range for {n} {self.view} episodes")
        if self.view == "play":
            return self._episodes[i]
        w = self._windows[i]
        return w.split, w.start, w.end

    def info(self) -> dict[str, np.ndarray]:
        """``split`` (0 train, 1 val), ``task`` (index into ``tasks``) and ``length`` (actions: frames
        - 1) per episode."""
        spans = [self._span(i) for i in range(len(self))]
        if self.view == "play":
            task = np.zeros(len(spans), np.int64)
        else:
            task = np.array([self._tasks.index(w.task) for w in self._windows], np.int64)
        return {
            "split": np.array([SPLIT_CODES[s] for s, _, _ in spans], np.int64),
            "task": task,
            "length": np.array([e - s for _, s, e in spans], np.int64),
        }

    def __getitem__(self, i: int) -> Mapping:
        """Episode ``i``: ``robot_obs`` (L, 15), ``scene_obs`` (L, 24) float64 over its L frames,
        ``actions``/``rel_actions`` (L - 1, 7) (read from the frame files when first asked for), and
        ``split``, ``index``, ``task``, ``level``, ``length``, ``first_frame`` (global index),
        ``instruction``, ``windows`` (play: the language windows inside it, frames relative to its
        start, ``end`` inclusive), ``emb`` (lang: its ``language.emb`` row)."""
        i = int(i)
        split, s, e = self._span(i)
        i = i % len(self)
        fields = {"split": split, "index": i, "length": e - s, "first_frame": s, "success": True}
        if self.view == "play":
            inside = [w for w in self.splits[split].windows if s <= w.start and w.end <= e]
            windows = [
                {"start": w.start - s, "end": w.end - s, "task": w.task, "instruction": w.instruction} for w in inside
            ]
            fields.update(task=0, level="play", instruction="", windows=windows, window_start=0)
        else:
            w = self._windows[i]
            emb = self.splits[split].lang_emb
            fields.update(
                task=self._tasks.index(w.task),
                level=w.task,
                instruction=w.instruction,
                windows=[],
                window_start=s,
                emb=None if emb is None else np.asarray(emb[w.emb_row]),
            )
        return LazyEpisode(fields, lambda: self.vectors(split, s, e))

    def vectors(self, split: str, start: int, end: int) -> dict[str, np.ndarray]:
        """``robot_obs``, ``scene_obs`` (n, ...) and ``actions``, ``rel_actions`` (n - 1, 7), float64,
        of frames ``start..end`` (inclusive) of ``split``."""
        sp = self.splits[split]
        rows = [sp.read(t, VECTORS) for t in range(start, end + 1)]
        out = {k: np.stack([r[k] for r in rows]).astype(np.float64) for k in VECTORS}
        out["actions"], out["rel_actions"] = out["actions"][:-1], out["rel_actions"][:-1]
        return out

    def frame(self, split: str, idx: int, keys=None) -> dict[str, np.ndarray]:
        """Global frame ``idx`` of ``split``: ``keys`` (default every vector and stored camera)."""
        return self.splits[split].read(idx, keys or [*VECTORS, *self.cameras])

    def frames(self, i: int, camera: str = "rgb_static", start: int = 0, stop: int | None = None) -> np.ndarray:
        """Frames ``start..stop`` (relative to episode ``i``'s first; default all) of ``camera``:
        (n, H, W, 3) uint8 or (n, H, W) float32, one frame file read each."""
        if camera not in CAMERAS:
            raise ValueError(f"camera {camera!r} is not one of {list(CAMERAS)}")
        split, s, e = self._span(int(i))
        n = e - s + 1
        stop = n if stop is None else int(stop)
        start = int(start)
        if not 0 <= start <= stop <= n:
            raise IndexError(f"frames {start}..{stop} out of range for an episode of {n} states")
        sp = self.splits[split]
        if start == stop:
            shape, dtype = CAMERAS[camera]
            return np.empty((0, *shape), dtype)
        return np.stack([sp.read(s + t, (camera,))[camera] for t in range(start, stop)])

    def digest(self) -> str:
        """A short digest of the directory: its metadata files' bytes and its frame files' count
        and total size (not their bytes: hashing hundreds of GB on every open is not affordable)."""
        h = hashlib.sha256(self.view.encode())
        for name, sp in sorted(self.splits.items()):
            h.update(name.encode())
            for f in (EPISODES_FILE, STATISTICS_FILE):
                if (sp.path / f).exists():
                    h.update((sp.path / f).read_bytes())
            if sp.lang_path is not None:
                h.update(sp.lang_path.read_bytes())
            h.update(f"{sp.frame_count}:{sp.frame_bytes}".encode())
        return h.hexdigest()[:12]
