"""Tabletop data for learning (thesis §4.1, spec §4.1-4.2): static-camera frames at training size,
CALVIN's 8-D proprio, relative actions, play windows for GCBC and language windows for CLIPT.

CPU training cannot afford decoding 200 x 200 frames for every window it draws, so a split is
decoded once, resized (by area averaging, as evaluation resizes the env's frames) and kept in
memory as arrays, cached as ``.npy`` beside the run. Windows are then index arithmetic.

Every reader here takes our shards or a CALVIN-format directory (``nlgoals.data.calvin``;
``open_dataset`` picks by what the path holds): CALVIN's play episodes stand for a play dataset's
and its language windows for a language dataset's."""

from __future__ import annotations

import copy
import functools
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional
from tqdm import tqdm

import nlgoals_rs
from nlgoals.atomic import write_atomically
from nlgoals.features import Features, backbone_digest, cached, instruction_table

#: Sizes of CALVIN's state vectors: ``robot_obs`` (TCP pose, gripper, 7 joints, gripper command)
#: and ``scene_obs`` (door, drawer, button, switch, bulb, LED, three 6-D block poses).
ROBOT_OBS_DIM, SCENE_OBS_DIM = 15, 24
#: The 8 proprio entries CALVIN's ``robot_no_joints`` keeps of the 15-D robot_obs: TCP position,
#: TCP Euler angles, gripper width, gripper command.
PROPRIO_INDICES = (0, 1, 2, 3, 4, 5, 6, 14)
#: The camera the policies and CLIPT see (CALVIN's ``rgb_static``).
CAMERA = "rgb_static"
SPLITS = {"train": 0, "val": 1}


def open_dataset(path: str | os.PathLike, view: str = "play"):
    """``nlgoals_rs.TabletopDataset`` of our shards, or for a CALVIN directory (``training/`` or
    ``validation/`` with ``ep_start_end_ids.npy``, or such a split directory) a
    ``nlgoals.data.calvin.CalvinDataset`` with the same surface, as its play episodes (``view="play"``)
    or its language windows (``"lang"``). CALVIN directories are opened once per process and view
    (opening lists every frame file) until the directory changes."""
    from nlgoals.data.calvin import is_calvin_dir

    if not is_calvin_dir(path):
        return nlgoals_rs.TabletopDataset(path)
    p = Path(path).resolve()
    dirs = [p, p / "training", p / "validation"]
    stamp = tuple(
        (d.stat().st_mtime_ns, d.stat().st_size) for d in [*dirs, *(d / "lang_annotations" for d in dirs)] if d.exists()
    )
    return _open_calvin(str(p), view, stamp)


@functools.lru_cache(maxsize=8)
def _open_calvin(path: str, view: str, stamp: tuple):
    from nlgoals.data.calvin import CalvinDataset

    return CalvinDataset(path, view)


def resize(frames, size: int) -> torch.Tensor:
    """uint8 (N, H, W, 3) -> uint8 (N, size, size, 3) by area averaging, rounded."""
    x = torch.as_tensor(frames)
    if tuple(x.shape[1:3]) == (size, size):
        return x.contiguous()
    y = functional.interpolate(x.permute(0, 3, 1, 2).float(), size=(size, size), mode="area")
    return y.round_().clamp_(0, 255).to(torch.uint8).permute(0, 2, 3, 1).contiguous()


class ProprioNormaliser:
    """CALVIN's proprio (spec §4.2): all 15 robot_obs entries standardised with the dataset's
    statistics (orientation included), then the 8 ``PROPRIO_INDICES`` kept."""

    def __init__(self, mean, std):
        mean, std = np.asarray(mean, np.float64), np.asarray(std, np.float64)
        if mean.shape != (ROBOT_OBS_DIM,) or std.shape != (ROBOT_OBS_DIM,):
            raise ValueError(
                f"robot_obs statistics must have {ROBOT_OBS_DIM} entries, got {mean.shape} and {std.shape}"
            )
        self.mean, self.std = mean, np.where(std > 1e-8, std, 1.0)  # a constant entry stays finite

    @classmethod
    def from_dataset(cls, path: str | os.PathLike) -> ProprioNormaliser:
        """From ``manifest.json``'s ``statistics.robot_obs`` (written by ``gen-dataset``), or a CALVIN
        directory's ``training/statistics.yaml``."""
        ds = open_dataset(path)
        if not isinstance(ds, nlgoals_rs.TabletopDataset):
            stats = (ds.statistics or {}).get("robot_obs")
            if stats is None:
                raise ValueError(f"{ds.statistics_path}: no robot_obs NormalizeVector statistics (mean, std)")
            return cls(stats["mean"], stats["std"])
        manifest = ds.manifest
        try:
            stats = manifest["statistics"]["robot_obs"]
            return cls(stats["mean"], stats["std"])
        except (TypeError, KeyError) as e:
            raise ValueError(f"{Path(path) / 'manifest.json'}: no statistics.robot_obs.{{mean,std}} ({e})") from None

    def __call__(self, robot_obs) -> np.ndarray:
        """(..., 15) -> (..., 8) float32."""
        x = (np.asarray(robot_obs, np.float64) - self.mean) / self.std
        return x[..., list(PROPRIO_INDICES)].astype(np.float32)

    def state(self) -> dict:
        """For checkpoints."""
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}


def _digest(path: str | os.PathLike, view: str = "play") -> str:
    from nlgoals.data.calvin import is_calvin_dir

    if is_calvin_dir(path):
        return f"calvin-{open_dataset(path, view).digest()}"
    return hashlib.sha256((Path(path) / "manifest.json").read_bytes()).hexdigest()[:12]


def _cached_array(path: Path, compute) -> np.ndarray:
    if path.exists():
        return np.load(path)
    a = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, lambda tmp: np.save(tmp, a))
    return a


class ShardFrames:
    """A play split's frames at one size, decoded from the shards (or a CALVIN directory's frame
    files) on demand, for datasets too big to hold decoded, e.g. CALVIN-sized play at 224 px:
    ~100 GB. Indexed like the in-memory array with row ids (B, T) of windows; windows are decoded
    in parallel threads (the decoders release the GIL)."""

    def __init__(self, path: str | os.PathLike, ids: np.ndarray, starts: np.ndarray, counts: np.ndarray, size: int):
        self.ids, self.starts, self.counts, self.size = ids, starts, counts, size
        self.ds = open_dataset(path, "play")
        self.threads = os.cpu_count() or 1

    def _window(self, rows: np.ndarray) -> np.ndarray:
        e = int(np.searchsorted(self.starts, rows[0], side="right") - 1)
        t = rows - self.starts[e]
        lo, hi = int(t.min()), int(t.max()) + 1
        return resize(self.ds.frames(int(self.ids[e]), CAMERA, lo, hi), self.size).numpy()[t - lo]

    def __getitem__(self, rows: np.ndarray) -> np.ndarray:
        """Frames (B, T, S, S, 3) of row ids (B, T), each row of ids within one episode."""
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(self.threads) as pool:
            return np.stack(list(pool.map(self._window, np.asarray(rows))))

    def __len__(self) -> int:
        return int(self.counts.sum())


def iterate_frames(frames, batch_size: int):
    """(first row, uint8 (n, S, S, 3)) chunks of an in-memory array, or of ``ShardFrames``
    episode by episode."""
    if isinstance(frames, ShardFrames):
        for lo, n in zip(frames.starts.tolist(), frames.counts.tolist(), strict=True):
            for c in range(0, n, batch_size):
                yield lo + c, frames[np.arange(lo + c, lo + min(c + batch_size, n))[None]][0]
    else:
        for lo in range(0, len(frames), batch_size):
            yield lo, np.ascontiguousarray(frames[lo : lo + batch_size])


@dataclass
class PlayArrays:
    """One split of a play dataset, flattened: row ``starts[e] + t`` is state ``t`` of episode ``e``."""

    #: Frames per state, uint8 (N, S, S, 3), per size: in memory, or ``ShardFrames``.
    frames: dict
    #: Normalised 8-D proprio per state, float32 (N, 8).
    proprio: np.ndarray
    #: ``rel_actions`` per state, float32 (N, 7); each episode's last state has a zero row.
    actions: np.ndarray
    #: First row of each episode (E,).
    starts: np.ndarray
    #: Actions per episode (E,); an episode has ``lengths + 1`` states.
    lengths: np.ndarray


def load_play(
    path: str | os.PathLike,
    split: str,
    sizes: tuple[int, ...],
    normaliser: ProprioNormaliser,
    cache_dir: str | os.PathLike,
    *,
    in_memory: bool = True,
    progress: bool = True,
    view: str = "play",
) -> PlayArrays:
    """Every state of ``split`` with its frames at each of ``sizes``: decoded once and cached in
    ``cache_dir`` (``in_memory``), or read from the shards as windows are drawn. ``view="lang"``
    reads a language dataset's windows as the episodes (a CALVIN directory's annotation windows)."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {sorted(SPLITS)}, got {split!r}")
    ds = open_dataset(path, view)
    if CAMERA not in ds.cameras:
        raise ValueError(f"{path}: the dataset stores no {CAMERA} frames (cameras: {ds.cameras})")
    info = ds.info()
    ids = np.flatnonzero(info["split"] == SPLITS[split])
    if len(ids) == 0:
        raise ValueError(f"{path}: no {split} episodes")
    lengths = info["length"][ids].astype(np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]])
    total = int((lengths + 1).sum())
    proprio = np.empty((total, 8), np.float32)
    actions = np.zeros((total, 7), np.float32)
    for e, i in enumerate(ids):
        ep = ds[int(i)]
        lo = starts[e]
        proprio[lo : lo + lengths[e] + 1] = normaliser(ep["robot_obs"])
        actions[lo : lo + lengths[e]] = ep["rel_actions"]
    if not in_memory:
        if view != "play":
            raise ValueError("language windows are read into memory (in_memory=True)")
        frames = {s: ShardFrames(path, ids, starts, lengths + 1, s) for s in sizes}
        return PlayArrays(frames, proprio, actions, starts, lengths)
    key = f"{_digest(path, view)}-{split}"
    missing = [s for s in sizes if not (Path(cache_dir) / f"frames-{key}-{s}.npy").exists()]
    decoded: dict[int, np.ndarray] = {}
    if missing:
        decoded = {s: np.empty((total, s, s, 3), np.uint8) for s in missing}
        for e, i in enumerate(tqdm(ids, desc=f"decoding {split} frames", disable=not progress, leave=False)):
            lo = starts[e]
            for c0 in range(0, int(lengths[e]) + 1, 256):  # bounded memory per call
                c1 = min(c0 + 256, int(lengths[e]) + 1)
                raw = ds.frames(int(i), CAMERA, c0, c1)
                for s in missing:
                    decoded[s][lo + c0 : lo + c1] = resize(raw, s).numpy()
    frames = {s: _cached_array(Path(cache_dir) / f"frames-{key}-{s}.npy", lambda s=s: decoded[s]) for s in sizes}
    return PlayArrays(frames, proprio, actions, starts, lengths)


@torch.no_grad()
def frame_features(backbone, frames, *, batch_size: int = 1024, progress: bool = False) -> np.ndarray:
    """Backbone features (N, u) float32 of uint8 frames (N, S, S, 3) (an array or ``ShardFrames``),
    computed on the backbone's device."""
    out = np.empty((len(frames), backbone.emb_dim), np.float32)
    device = next(backbone.parameters()).device
    chunks = iterate_frames(frames, batch_size)
    for lo, chunk in tqdm(chunks, desc="backbone features", disable=not progress, leave=False):
        x = torch.from_numpy(chunk).to(device).permute(0, 3, 1, 2)
        out[lo : lo + len(x)] = backbone.encode_images(x).float().cpu().numpy()
    return out


def play_windows(lengths: np.ndarray, min_len: int, max_len: int, stride: int, rng: np.random.Generator) -> np.ndarray:
    """Windows (W, 3) of ``[episode, first state, frames]``: one starting every ``stride`` states,
    each ``min_len..max_len`` frames long (uniform), cut at the episode's end (CALVIN's loader).
    A window's frames are states whose actions are known, so it never covers the final state."""
    if not 1 <= min_len <= max_len:
        raise ValueError(f"window lengths must satisfy 1 <= min <= max, got {min_len}..{max_len}")
    if stride < 1:
        raise ValueError(f"window stride must be >= 1, got {stride}")
    rows = []
    for e, n in enumerate(np.asarray(lengths).tolist()):
        first = np.arange(0, n - min_len + 1, stride)
        if len(first) == 0:
            continue
        size = np.minimum(rng.integers(min_len, max_len + 1, len(first)), n - first)
        rows.append(np.stack([np.full(len(first), e), first, size], axis=1))
    if not rows:
        raise ValueError(f"no episode is long enough for a window of {min_len} frames")
    return np.concatenate(rows).astype(np.int64)


def window_rows(arrays: PlayArrays, windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row ids (B, T) of the windows' states, padded by repeating the last, and lengths (B,)."""
    lens = windows[:, 2]
    steps = np.minimum(np.arange(lens.max()), (lens - 1)[:, None])
    return arrays.starts[windows[:, 0]][:, None] + windows[:, 1][:, None] + steps, lens


@torch.no_grad()
def encode_windows(
    backbone, path: str | os.PathLike, *, frame_size: int, progress: bool = True
) -> dict[str, np.ndarray]:
    """Backbone features of every language episode's first frame, last frame and instruction."""
    ds = open_dataset(path, "lang")
    if CAMERA not in ds.cameras:
        raise ValueError(f"{path}: the dataset stores no {CAMERA} frames (cameras: {ds.cameras})")
    info = ds.info()
    n = len(ds)
    pairs = np.empty((n, 2, frame_size, frame_size, 3), np.uint8)
    texts = []
    for i in tqdm(range(n), desc="language windows", disable=not progress, leave=False):
        length = int(info["length"][i])
        pairs[i, 0] = resize(ds.frames(i, CAMERA, 0, 1), frame_size)[0].numpy()
        pairs[i, 1] = resize(ds.frames(i, CAMERA, length, length + 1), frame_size)[0].numpy()
        texts.append(ds[i]["instruction"])
    feats = frame_features(backbone, pairs.reshape(-1, frame_size, frame_size, 3)).reshape(n, 2, -1)
    distinct, text_id = instruction_table(texts)
    text = backbone.encode_text(list(distinct)).numpy()
    return {
        "start": feats[:, 0],
        "end": feats[:, 1],
        "text": text[text_id],
        "texts": distinct,
        "text_id": text_id,
        "task": info["task"],
        "split": info["split"],
    }


def window_features(backbone, path: str | os.PathLike, cache_dir: str | os.PathLike, *, frame_size: int, progress=True):
    """``encode_windows`` as ``nlgoals.features.Features``, cached under the dataset's and
    backbone's digests."""
    digest = backbone_digest(backbone)
    file = Path(cache_dir) / f"windows-{_digest(path, 'lang')}-{digest}-{frame_size}.npz"

    def compute() -> Features:
        arrays = encode_windows(backbone, path, frame_size=frame_size, progress=progress)
        return Features({**arrays, "frame_size": frame_size, "digest": digest})

    return cached(file, compute)


def goal_pairs(path: str | os.PathLike, split: str, frame_size: int) -> tuple[np.ndarray, list[str]]:
    """(last frames uint8 (N, S, S, 3), instructions) of a language dataset's ``split``: the
    backbone's pre-training pairs."""
    ds = open_dataset(path, "lang")
    info = ds.info()
    ids = np.flatnonzero(info["split"] == SPLITS[split])
    frames = np.empty((len(ids), frame_size, frame_size, 3), np.uint8)
    texts = []
    for k, i in enumerate(ids):
        length = int(info["length"][i])
        frames[k] = resize(ds.frames(int(i), CAMERA, length, length + 1), frame_size)[0].numpy()
        texts.append(ds[int(i)]["instruction"])
    return frames, texts


class PairBatches:
    """Re-iterable batches ``{"frames": (B, 1, 3, S, S), "text": [...]}`` of (frame, text) pairs,
    shuffled afresh on every pass when ``seed`` is given (the backbone's pre-training input)."""

    def __init__(self, frames: np.ndarray, texts: list[str], batch_size: int, seed: int | None):
        self.frames, self.texts, self.batch_size = torch.from_numpy(frames), texts, batch_size
        self.rng = np.random.default_rng(seed) if seed is not None else None

    def __len__(self) -> int:
        return (
            max(1, len(self.texts) // self.batch_size)
            if self.rng is not None
            else -(-len(self.texts) // self.batch_size)
        )

    def split(self, fraction: float, seed: int) -> tuple[PairBatches, PairBatches]:
        """(fit, held out): a seeded ``fraction`` of the pairs set aside, in fixed order, for model
        selection; the rest keep this source's shuffling."""
        n = len(self.texts)
        order = np.random.default_rng(seed).permutation(n)
        held, fit = np.sort(order[: round(n * fraction)]), np.sort(order[round(n * fraction) :])
        return self._subset(fit, copy.deepcopy(self.rng)), self._subset(held, None)

    def _subset(self, ids: np.ndarray, rng) -> PairBatches:
        out = PairBatches.__new__(PairBatches)
        out.frames, out.texts = self.frames[ids], [self.texts[i] for i in ids]
        out.batch_size, out.rng = self.batch_size, rng
        return out

    def __iter__(self):
        n = len(self.texts)
        order = self.rng.permutation(n) if self.rng is not None else np.arange(n)
        stop = n - n % self.batch_size if self.rng is not None and n >= self.batch_size else n
        for lo in range(0, stop, self.batch_size):
            b = order[lo : lo + self.batch_size]
            yield {"frames": self.frames[b].permute(0, 3, 1, 2).unsqueeze(1), "text": [self.texts[i] for i in b]}
